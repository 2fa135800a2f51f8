"""Road excitation: ISO 8608 roughness, the white road-rate model (eqs. 4-8) and profiles.

The road height PSD is ``Gd(n) = Gd(n0) (n / n0)^-2`` with ``n0 = 0.1`` cycle/m, so at speed v
the road rate ``w1 = z0'`` is white noise of intensity ``Rw = pi Sw``, ``Sw = 0.02 pi Gd(n0) v``.

Every profile gives, on the sample grid ``t_k = k Ts``, the height ``z0(k)`` and the mean rate
``w1(k)`` over ``[t_k, t_k+1]`` so that ``z0(k+1) = z0(k) + Ts w1(k)`` (the co-simulation's timing contract).

A measured profile (``road.profile = "file"``, ``road.path``) is a CSV text file that both FMU
families read by the same rules, with the same messages (``native/fmi/model_road.c`` follows this
text):

* ``road.path`` names a regular file (not a FIFO, device, directory or socket) of at most
  :data:`MAX_PROFILE_BYTES` bytes (16 MiB) and :data:`MAX_PROFILE_ROWS` rows (500,000 lines,
  every kind counted). It is opened without blocking and read once, when the road is built.
* Rows end with LF or CR LF; a UTF-8 byte order mark at the start of the file is ignored. Row
  numbers count every line of the file from 1.
* A row that is empty, holds only blanks (spaces, tabs), or whose first non-blank character is
  ``#`` is skipped.
* A data row is two fields separated by one comma: distance (m), height (m). Each field is a
  decimal number with optional blanks around it,
  ``blanks? [+-]? (digits ("." digits?)? | "." digits) ([eE] [+-]? digits)? blanks?``,
  and nothing else: no hexadecimal, inf, nan, underscores, quotes or other white space. A number
  beyond the range of a double (``1e999``) is refused; one below it reads as 0 or a subnormal.
* The first row that is not skipped may be a header (anything that is not a data row); every
  later row that is not skipped must be a data row.
* The data: at least 2 rows, distance increasing strictly, ``|distance| <= 1e9`` m
  (:data:`MAX_ROAD_DISTANCE`), ``|height| <= 10`` m (:data:`MAX_ROAD_HEIGHT`).
* A refusal names the row and quotes at most the first :data:`PROFILE_FIELD_SHOWN` characters of
  the offending field (never a whole row), so a file that is not a profile is not copied into
  messages.
"""

import errno
import math
import os
import re
import stat
from dataclasses import dataclass

import numpy as np

from ..common.errors import (MAX_STEPS, ParameterError, ProfileEndError, check_count, check_reals, check_record,
                             check_seed, shown, steps_of)
from .noise import PREVIEW_STREAM, ROAD_STREAM, Stream, check_generator_state, standard_normals
from .schema import check

#: Largest road height (m) a profile may reach, either way.
MAX_ROAD_HEIGHT = 10.0

#: Largest distance (m) a profile may name, either way: five times the longest run (200 m/s for 1e6 s).
MAX_ROAD_DISTANCE = 1.0e9

#: Largest profile file (bytes): 16 MiB, read and checked in well under a second.
MAX_PROFILE_BYTES = 16 * 1024 * 1024
#: The limit as the messages of both families show it: "16777216 bytes (16 MiB)".
MAX_PROFILE_BYTES_SHOWN = f"{MAX_PROFILE_BYTES} bytes ({MAX_PROFILE_BYTES / 2**20:g} MiB)"

#: Most rows (lines of the file: data, header, comments and empty ones) a profile file may have.
MAX_PROFILE_ROWS = 500_000

#: Characters of an offending field that a profile's message quotes.
PROFILE_FIELD_SHOWN = 20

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


#: One field of a data row (the module docstring's grammar).
_DECIMAL = re.compile(rb"[ \t]*[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[ \t]*")

#: Bytes a data row may hold (its CR only at its end): a fast first test; float() then judges
#: each field, and over these characters it accepts exactly the grammar of _DECIMAL.
_DATA_BYTES = np.zeros(256, dtype=bool)
_DATA_BYTES[list(b"0123456789+-.eE \t,\n\r")] = True

_BOM = b"\xef\xbb\xbf"

_FILE_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
               (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _read_profile_file(name):
    """The bytes of the profile file ``name``: a regular file of at most MAX_PROFILE_BYTES.

    Opened without blocking (a FIFO with no writer does not hang), then judged by fstat of the
    opened descriptor, so that what is read is what was judged.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(name, flags)
    except OSError as exc:
        if exc.errno == errno.ENOENT:
            raise ParameterError(f"road.path must name an existing file, got {shown(name)}") from None
        raise ParameterError(f"road.path must name a readable file, got {shown(name)} ({exc.strerror})") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = next((text for test, text in _FILE_KINDS if test(mode)), "not a regular file")
            raise ParameterError(f"road.path must name a regular file, got {shown(name)}, {kind}")
        chunks, size = [], 0
        while size <= MAX_PROFILE_BYTES:  # a file may be longer than fstat said (/proc)
            chunk = os.read(fd, MAX_PROFILE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise ParameterError(f"road.path must name a readable file, got {shown(name)} ({exc.strerror})") from None
    finally:
        os.close(fd)
    if size > MAX_PROFILE_BYTES:
        raise ParameterError(f"road profile {name} is larger than {MAX_PROFILE_BYTES_SHOWN}, the limit")
    return b"".join(chunks)


def _field_text(field):
    """The first PROFILE_FIELD_SHOWN characters of a field (blanks around it removed), quoted, with
    every byte outside printable ASCII as ``\\xNN``; ``...`` follows a longer field."""
    field = field.strip(b" \t")
    text = "".join(chr(b) if 0x20 <= b < 0x7F and b not in b"'\\" else
                   (f"\\{chr(b)}" if b in b"'\\" else f"\\x{b:02x}") for b in field[:PROFILE_FIELD_SHOWN])
    return f"'{text}'" + ("..." if len(field) > PROFILE_FIELD_SHOWN else "")


def _row_refusal(name, number, row):
    """The message refusing row ``number`` (its bytes ``row``, the line end removed) as a data row."""
    fields = row.split(b",")
    start = f"road profile {name}: row {number} must be two numbers (distance, height)"
    if len(fields) != 2:
        return f"{start}, got {len(fields)} field{'s' if len(fields) != 1 else ''}"
    for i, field in enumerate(fields, start=1):
        if not _DECIMAL.fullmatch(field):
            return f"{start}, field {i} is not a decimal number: {_field_text(field)}"
        if math.isinf(float(field)):
            return f"{start}, field {i} is beyond the range of a double: {_field_text(field)}"
    return None


def _number_or_nan(field):
    try:
        return float(field)
    except ValueError:
        return math.nan


def _first_non_blank(buf, starts, stops):
    """Index of the first byte of each row ``buf[starts:stops]`` that is not a blank (``stops`` if none)."""
    first = starts.copy()
    rows = np.flatnonzero(starts < stops)
    for _ in range(4):  # rows rarely start with more blanks: for the rest, every non-blank byte's index
        at = buf[first[rows]]
        rows = rows[(at == ord(" ")) | (at == ord("\t"))]
        first[rows] += 1
        rows = rows[first[rows] < stops[rows]]
        if not rows.size:
            return first
    non_blank = np.append(np.flatnonzero((buf != ord(" ")) & (buf != ord("\t"))), buf.size)
    first[rows] = np.minimum(non_blank[np.searchsorted(non_blank, first[rows])], stops[rows])
    return first


def _parse_profile(data, name):
    """Distance and height (m) of the data rows of a profile file's bytes (rules: module docstring).

    Vectorized over the whole file (a loop over rows would take seconds on the largest one); the
    first refused row in file order is described by :func:`_row_refusal`.
    """
    if data.startswith(_BOM):
        data = data[len(_BOM):]
    buf = np.frombuffer(data, dtype=np.uint8)
    size = buf.size
    ends = np.flatnonzero(buf == ord("\n"))
    count = ends.size + (1 if size and buf[-1] != ord("\n") else 0)
    if count > MAX_PROFILE_ROWS:
        raise ParameterError(f"road profile {name} has more than {MAX_PROFILE_ROWS} rows, the limit")
    if count == 0:
        return np.zeros(0), np.zeros(0)
    starts = np.concatenate(([0], ends + 1))[:count]
    stops = np.append(ends, size)[:count]  # each row without its LF
    returns = np.flatnonzero(buf == ord("\r"))
    inner = returns[(returns + 1 < size) & (buf[np.minimum(returns + 1, size - 1)] != ord("\n"))]
    cr = (stops > starts) & (buf[np.maximum(stops - 1, 0)] == ord("\r"))
    stops = stops - cr  # ... and without its CR
    first = _first_non_blank(buf, starts, stops)
    content = (first < stops) & (buf[np.minimum(first, size - 1)] != ord("#"))
    commas = np.flatnonzero(buf == ord(","))
    one_comma = np.diff(np.searchsorted(commas, np.append(starts, size))) == 1
    others = np.logical_or.reduceat(~_DATA_BYTES[buf], starts)  # a byte no data row holds (CR aside)
    candidate = content & one_comma & ~others
    candidate[np.searchsorted(starts, inner, side="right") - 1] = False  # a CR inside the row
    candidate = np.flatnonzero(candidate)
    decimal = np.zeros(count, dtype=bool)  # two decimal numbers
    finite = np.zeros(count, dtype=bool)   # ... within the range of a double: a data row
    values = np.zeros((0, 2))
    if candidate.size:
        keep = np.zeros(count, dtype=bool)
        keep[candidate] = True
        text = buf[np.repeat(keep, np.diff(np.append(starts, size)))].tobytes()
        fields = text.replace(b"\r", b"").replace(b",", b"\n").split(b"\n")[:2 * candidate.size]
        try:
            values = np.fromiter(map(float, fields), dtype=float, count=len(fields)).reshape(-1, 2)
        except ValueError:  # some field is not a number (nan marks it: float() never gives nan here)
            values = np.fromiter(map(_number_or_nan, fields), dtype=float, count=len(fields)).reshape(-1, 2)
        decimal[candidate] = ~np.isnan(values).any(axis=1)
        finite[candidate] = np.isfinite(values).all(axis=1)
    listed = np.flatnonzero(content)
    refused = listed[~finite[listed]]
    if listed.size and not decimal[listed[0]]:  # one header row is allowed, before the data
        refused = refused[1:]
    if refused.size:
        i = refused[0]
        raise ParameterError(_row_refusal(name, i + 1, data[starts[i]:stops[i]]))
    rows = values[finite[candidate]]
    return rows[:, 0], rows[:, 1]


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

        The file's rules and limits are those of the module docstring. Raises
        :class:`ParameterError` naming the path, the row and the rule.
        """
        name = os.fspath(path)
        distance, height = _parse_profile(_read_profile_file(name), name)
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
