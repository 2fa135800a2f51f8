"""Road excitation: ISO 8608 roughness, the white road-rate model (eqs. 4-8) and profiles.

The road height PSD is ``Gd(n) = Gd(n0) (n / n0)^-2`` with ``n0 = 0.1`` cycle/m, so at speed v
the road rate ``w1 = z0'`` is white noise of intensity ``Rw = pi Sw``, ``Sw = 0.02 pi Gd(n0) v``.

Every profile gives, on the sample grid ``t_k = k Ts``, the height ``z0(k)`` and the mean rate
``w1(k)`` over ``[t_k, t_k+1]`` so that ``z0(k+1) = z0(k) + Ts w1(k)`` (the co-simulation's timing contract).

A measured profile (``road.profile = "file"``, ``road.path``) is a CSV text file of distance and height
(m) that :mod:`.road_profile` reads, by the rules and limits written there, into a :class:`MeasuredRoad`.
"""

import math
import os
from dataclasses import dataclass

import numpy as np

from ..common.errors import (MAX_STEPS, ParameterError, ProfileEndError, check_count, check_reals, check_record,
                             check_seed, steps_of)
from .noise import PREVIEW_STREAM, ROAD_STREAM, Stream, check_generator_state, standard_normals
from .road_profile import read_profile
from .schema import check

#: Largest road height (m) a profile may reach, either way.
MAX_ROAD_HEIGHT = 10.0

#: Largest distance (m) a profile may name, either way: five times the longest run (200 m/s for 1e6 s).
MAX_ROAD_DISTANCE = 1.0e9

#: Samples a road draws ahead at a time (it holds about one block, whatever the run's length).
ROAD_BLOCK = 4096

#: Gd(n0) (m^3) of the ISO 8608 class means, n0 = 0.1 cycle/m.
ISO_8608_ROUGHNESS = {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")}


def roughness_of_class(iso_class):
    """Return Gd(n0) (m^3) of an ISO 8608 class letter ``"A"`` ... ``"H"``."""
    if not isinstance(iso_class, str) or iso_class.upper() not in ISO_8608_ROUGHNESS:
        raise ParameterError(f"road.iso_class must be one of A-H, got {iso_class!r}")
    return ISO_8608_ROUGHNESS[iso_class.upper()]


def road_rate_intensity(roughness, speed):
    """White-noise intensity ``Rw = 0.02 pi^2 Gd(n0) v`` (m^2/s) of the road rate (eqs. 7-8).

    Parameters
    ----------
    roughness : float
        Gd(n0), m^3, > 0.
    speed : float
        Vehicle speed v, m/s, > 0.
    """
    roughness = check("road.roughness", roughness)
    speed = check("road.speed", speed)
    return math.pi * (0.02 * math.pi * roughness * speed)


@dataclass(frozen=True)
class RandomRoad:
    """A random road: ``w1(k)`` independent, normal, of variance ``Rw / Ts``.

    ``w1(k)`` is sample k of the road stream of ``seed`` (:mod:`~suspension_preview.core.noise`), so a
    longer request extends a shorter one without changing it.
    """

    roughness: float
    speed: float
    seed: int

    def __post_init__(self):
        road_rate_intensity(self.roughness, self.speed)

    def rates(self, sample_time, count):
        """Road rate ``w1(0 .. count-1)`` (m/s), shape (count,)."""
        return self.rates_from(sample_time, 0, count)

    def rate_scale(self, sample_time):
        """``sqrt(Rw / Ts)`` (m/s), the standard deviation of one rate sample."""
        return math.sqrt(road_rate_intensity(self.roughness, self.speed) / sample_time)

    def rates_from(self, sample_time, start, count):
        """Road rate ``w1(start .. start+count-1)`` (m/s), shape (count,): the scale times samples
        ``start ..`` of the road stream."""
        rates = standard_normals(self.seed, ROAD_STREAM, count, start)
        rates *= self.rate_scale(sample_time)
        return rates

    def samples(self, sample_time, count):
        """Heights ``z0(0 .. count)`` (m) and rates ``w1(0 .. count-1)`` (m/s)."""
        rates = self.rates(sample_time, count)
        return heights_from_rates(rates, sample_time), rates


@dataclass(frozen=True)
class BumpRoad:
    """The single long bump of eq. 53: ``z0 = Am/2 (1 - cos(2 pi v (t - t0) / L))`` over one length.

    Parameters: ``height`` Am (m), ``length`` L (m), ``speed`` v (m/s), ``start`` t0 (s) of flat
    road before the bump.
    """

    height: float
    length: float
    speed: float
    start: float

    def __post_init__(self):
        check("road.bump_height", self.height)
        check("road.bump_length", self.length)
        check("road.speed", self.speed)
        check("road.bump_start", self.start)

    def height_at(self, time):
        """Road height (m) under the wheel at ``time`` (s), array-like."""
        s = self.speed * (np.asarray(time, dtype=float) - self.start)
        inside = (s >= 0.0) & (s <= self.length)
        return np.where(inside, 0.5 * self.height * (1.0 - np.cos(2.0 * np.pi * s / self.length)), 0.0)

    def samples(self, sample_time, count):
        """Heights ``z0(0 .. count)`` (m) and mean rates ``w1(0 .. count-1)`` (m/s)."""
        heights = self.height_at(sample_time * np.arange(count + 1))
        return heights, np.diff(heights) / sample_time



@dataclass(frozen=True)
class MeasuredRoad:
    """A measured profile: height (m) against distance (m), linearly interpolated.

    The wheel starts at the first distance and moves at ``speed`` (m/s).
    """

    distance: tuple
    height: tuple
    speed: float
    path: str = ""

    def __post_init__(self):
        check("road.speed", self.speed)
        d = np.asarray(self.distance, dtype=float)
        h = np.asarray(self.height, dtype=float)
        where = f" in {self.path}" if self.path else ""
        if d.ndim != 1 or d.shape != h.shape or d.size < 2:
            raise ParameterError(f"road profile{where} must have at least 2 rows of distance, height; "
                                 f"got {d.size}")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(h))):
            raise ParameterError(f"road profile{where} must hold finite numbers only")
        if np.any(np.abs(d) > MAX_ROAD_DISTANCE):
            row = int(np.argmax(np.abs(d) > MAX_ROAD_DISTANCE)) + 1
            raise ParameterError(f"road profile{where}: distances must lie within +-{MAX_ROAD_DISTANCE:g} m, "
                                 f"data row {row} has {float(d[row - 1])!r} m")
        if np.any(np.abs(h) > MAX_ROAD_HEIGHT):
            row = int(np.argmax(np.abs(h) > MAX_ROAD_HEIGHT)) + 1
            raise ParameterError(f"road profile{where}: heights must lie within +-{MAX_ROAD_HEIGHT:g} m, "
                                 f"data row {row} has {float(h[row - 1])!r} m")
        if np.any(np.diff(d) <= 0.0):
            row = int(np.argmax(np.diff(d) <= 0.0)) + 2
            raise ParameterError(f"road profile{where}: distance must increase strictly, "
                                 f"row {row} has {float(d[row - 1])!r} after {float(d[row - 2])!r}")

    @classmethod
    def from_csv(cls, path, speed):
        """Read a profile file of ``distance, height`` (m) rows, with or without a header row.

        The file's rules and limits are those of :mod:`.road_profile`. Raises
        :class:`ParameterError` naming the path, the row and the rule.
        """
        name = os.fspath(path)
        distance, height = read_profile(name)
        return cls(distance=tuple(distance.tolist()), height=tuple(height.tolist()), speed=speed, path=name)

    @property
    def duration(self):
        """Time (s) the wheel takes to cross the whole profile."""
        return (self.distance[-1] - self.distance[0]) / self.speed

    def height_at(self, time):
        """Road height (m) under the wheel at ``time`` (s); past the end raises ProfileEndError."""
        s = self.distance[0] + self.speed * np.asarray(time, dtype=float)
        end = self.distance[-1] * (1.0 + 1e-12)
        if np.any(s > end):
            raise ProfileEndError(
                f"road profile {self.path or '(measured)'} ends at {self.distance[-1]!r} m, "
                f"the run needs {float(np.max(s))!r} m at {self.speed!r} m/s")
        return np.interp(s, self.distance, self.height)

    def samples(self, sample_time, count):
        """Heights ``z0(0 .. count)`` (m) and mean rates ``w1(0 .. count-1)`` (m/s)."""
        heights = self.height_at(sample_time * np.arange(count + 1))
        return heights, np.diff(heights) / sample_time


def heights_from_rates(rates, sample_time, initial_height=0.0):
    """``z0(k+1) = z0(k) + Ts w1(k)`` along the last axis; shape (..., count + 1)."""
    rates = np.asarray(rates, dtype=float)
    heights = np.empty(rates.shape[:-1] + (rates.shape[-1] + 1,))
    heights[..., 0] = initial_height
    np.cumsum(sample_time * rates, axis=-1, out=heights[..., 1:])
    heights[..., 1:] += initial_height
    return heights


class RoadWithLookahead:
    """A road profile read on the sample grid, with the look-ahead sensor (the road FMU's core).

    At ``t_k`` it shows the height ``z0(k)`` (m), the mean rate ``w1(k)`` (m/s) over
    ``[t_k, t_k+1]`` and the look-ahead reading ``yw(k) = w1(k + Np) + eta(k)`` (m/s), eta of
    variance ``R_eta / Ts`` from the preview stream of ``noise_seed``. The profile is drawn
    ahead in blocks and only a window of it is held (flat memory on any run length); a measured one raises :class:`ProfileEndError` when the reading
    would run past its end.

    Parameters
    ----------
    profile : RandomRoad, BumpRoad or MeasuredRoad
    sample_time : float     Ts (s)
    preview : float         look-ahead time Tp (s), a whole number of samples
    preview_intensity : float   R_eta (m^2/s), > 0
    noise_seed : int
    """

    def __init__(self, profile, sample_time, preview, preview_intensity, noise_seed):
        self.profile = profile
        self.sample_time = check("controller.sample_time", sample_time)
        self.preview_steps = steps_of("controller.preview", check("controller.preview", preview), self.sample_time)
        self.eta_scale = math.sqrt(check("noise.preview", preview_intensity) / self.sample_time)
        self.noise_seed = check_seed("noise.seed", noise_seed)
        self.reset()

    @classmethod
    def from_scenario(cls, scenario):
        """The road and look-ahead sensor of a :class:`~suspension_preview.core.scenario.Scenario`."""
        return cls(scenario.road.make_profile(), scenario.controller.sample_time, scenario.controller.preview,
                   scenario.noise.preview, scenario.noise.seed)

    def reset(self):
        """Back to ``k = 0`` with the noise and road streams restarted."""
        self.step_count = 0
        self._rng = Stream(self.noise_seed, PREVIEW_STREAM)
        self.eta = self._rng.normal() * self.eta_scale
        self._restart_profile()
        self._ensure(self.preview_steps + 1)

    def _restart_profile(self):
        """Hold nothing but ``z0(0)``."""
        self._first = 0  # index k of _heights[0] and _rates[0]
        if isinstance(self.profile, RandomRoad):
            self._heights = np.zeros(1)
        else:
            self._heights = self.profile.height_at(np.zeros(1))
        self._rates = np.zeros(0)

    def _ensure(self, count):
        """Have rates ``w1(k .. count-1)`` at hand, from the current ``k``, and let go of older samples.

        Samples are drawn ahead in blocks of :data:`ROAD_BLOCK` and only a window of them is held, so
        the memory does not grow with the run's length. The values equal those of the profile's
        ``samples`` over the whole run, bit for bit.
        """
        limit = math.inf  # how far a block may reach
        if isinstance(self.profile, MeasuredRoad):
            available = int(math.floor(self.profile.duration / self.sample_time * (1 + 1e-12)))
            if count > available:  # past the end: ProfileEndError names the distance the run needs
                self.profile.height_at(self.sample_time * np.arange(count, count + 1))
            limit = max(available, count)
        while self._first + self._rates.size < count:
            end = self._first + self._rates.size  # rates w1(_first .. end-1) are held
            heights, rates = self._draw(end, int(min(end + ROAD_BLOCK, limit)))
            keep = max(min(self.step_count, end) - self._first, 0)
            self._heights = np.concatenate((self._heights[keep:], heights))
            self._rates = np.concatenate((self._rates[keep:], rates))
            self._first += keep

    def _draw(self, end, stop):
        """Heights ``z0(end+1 .. stop)`` (m) and rates ``w1(end .. stop-1)`` (m/s) after the held ones."""
        ts, last = self.sample_time, self._heights[-1]
        if isinstance(self.profile, RandomRoad):
            rates = self.profile.rates_from(ts, end, stop - end)
            steps = ts * rates
            steps[0] += last  # the running sum of RandomRoad.samples, continued: the same rounding
            return np.cumsum(steps), rates
        heights = self.profile.height_at(ts * np.arange(end + 1, stop + 1))
        return heights, np.diff(np.concatenate(([last], heights))) / ts

    def outputs(self):
        """``road_height`` (m), ``road_rate`` (m/s) and ``preview_measurement`` (m/s) at ``t_k``."""
        k = self.step_count - self._first
        return {"road_height": float(self._heights[k]), "road_rate": float(self._rates[k]),
                "preview_measurement": float(self._rates[k + self.preview_steps]) + self.eta}

    def step(self):
        """Advance to ``t_k+1``; raises ProfileEndError if a measured profile runs out."""
        self._ensure(self.step_count + 2 + self.preview_steps)
        self.step_count += 1
        self.eta = self._rng.normal() * self.eta_scale

    def get_state(self):
        """Everything that evolves, as plain Python data."""
        return {"step_count": self.step_count, "eta": self.eta, "rng": self._rng.get_state()}

    def set_state(self, saved):
        """Restore what :meth:`get_state` returned. Every field is checked first (ParameterError
        naming it): the step count within 0..MAX_STEPS and, for a measured profile, with
        its readings on the profile (ProfileEndError otherwise), eta a number, the look-ahead
        stream at sample ``step_count + 1`` (the one after eta's); a refused state leaves the road as it was."""
        check_record("road state", saved, ("step_count", "eta", "rng"))
        step_count = check_count("road state step_count", saved["step_count"], 0, MAX_STEPS)
        eta = float(check_reals("road state eta", [saved["eta"]], 1)[0])
        rng = check_generator_state("road state rng", saved["rng"], PREVIEW_STREAM, step_count + 1)
        if isinstance(self.profile, MeasuredRoad):
            needed = step_count + 1 + self.preview_steps
            if needed > int(math.floor(self.profile.duration / self.sample_time * (1 + 1e-12))):
                self.profile.height_at(self.sample_time * np.arange(needed, needed + 1))  # ProfileEndError
        self._rng.index = rng["index"]
        self.step_count, self.eta = step_count, eta
        if self.step_count < self._first:  # back before the held window: draw the profile again
            self._restart_profile()
        self._ensure(self.step_count + 1 + self.preview_steps)
