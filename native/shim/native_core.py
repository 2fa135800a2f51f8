"""Build the native core with its ctypes shim and call it from Python (tests and benchmarks only).

:func:`build` compiles ``native/src/*.c`` and ``native/shim/sp_shim.c`` with gcc into a shared
library; :class:`NativeCore` loads it and wraps the shim's flat entry points in functions that take
and return numpy arrays. The mapping from a :class:`~suspension_preview.core.scenario.Scenario` to the
native design inputs is :func:`design_parameters`, the one place that reads the scenario.
"""

import ctypes
import re
import subprocess
from pathlib import Path

import numpy as np

from suspension_preview.fmi.native import STRICT_CFLAGS

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ROOT / "src"
SHIM = Path(__file__).resolve().with_name("sp_shim.c")

#: The project's flags (``suspension_preview.fmi.native.STRICT_CFLAGS``; every symbol stays visible for
#: ctypes). -ffp-contract=off is gcc's default in ISO mode (-std=c99); it is spelled out because the
#: generator's platform independence relies on it.
CFLAGS = STRICT_CFLAGS

ROAD_KINDS = {"random": 0, "bump": 1, "measured": 2}

#: sp_method, in the order of its values: how a design is solved and how a controller steps.
METHODS = ("structured", "dense")

_d = ctypes.c_double
_dp = ctypes.POINTER(ctypes.c_double)
_int = ctypes.c_int
_ip = ctypes.POINTER(ctypes.c_int)
_size = ctypes.c_size_t
_u64 = ctypes.c_uint64
_vp = ctypes.c_void_p
_cp = ctypes.c_char_p


def build(out_dir, compiler="gcc"):
    """Compile the core and the shim into ``out_dir/libsp_core.so``; return its path."""
    out = Path(out_dir) / "libsp_core.so"
    sources = sorted(str(p) for p in SOURCES.glob("*.c")) + [str(SHIM)]
    cmd = [compiler, *CFLAGS, "-fPIC", "-shared", "-I", str(SOURCES), *sources, "-o", str(out), "-lm"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"compiling the native core failed:\n{' '.join(cmd)}\n{result.stderr}")
    return out


def status_codes():
    """``{name: value}`` of the ``sp_status`` enum, read from ``sp_errors.h`` (its one definition)."""
    text = (SOURCES / "sp_errors.h").read_text()
    body = text[text.index("typedef enum sp_status"):text.index("} sp_status;")]
    names = re.findall(r"^\s*(SP_[A-Z_]+)\s*(?:=\s*0)?\s*,", body, flags=re.M)
    return {name: value for value, name in enumerate(names)}


def design_parameters(scenario):
    """The 15 design numbers of the shim, in its order, from a Scenario (today's API).

    ms mu ks cs kt | rho1 rho2 rho3 rho4 | Ts roughness speed | Rv1 Rv2 R_eta, then l and Np.
    """
    car, c, n, r = scenario.vehicle, scenario.controller, scenario.noise, scenario.road
    w = c.weights
    values = [car.sprung_mass, car.unsprung_mass, car.suspension_stiffness, car.suspension_damping,
              car.tire_stiffness, w.body_acceleration, w.suspension_travel, w.tire_deflection, w.control_force,
              c.sample_time, r.roughness_value, r.speed, n.suspension_travel, n.body_acceleration, n.preview]
    return [float(v) for v in values], c.delay_steps, c.preview_steps


def _array(values, dtype=float):
    return np.ascontiguousarray(values, dtype=dtype)


def _ptr(array):
    return array.ctypes.data_as(_dp)


class NativeError(RuntimeError):
    """A native call returned an error status."""

    def __init__(self, status, message):
        super().__init__(f"status {status}: {message}")
        self.status = status


class NativeCore:
    """The compiled core, loaded with ctypes."""

    def __init__(self, library_path):
        self.lib = lib = ctypes.CDLL(str(library_path))
        sig = {
            "shim_status_message": (_cp, [_int]),
            "shim_discretize": (_int, [_dp, _dp, _d, _int, _dp, _cp, _size]),
            "shim_solve_dare": (_int, [_size, _size, _dp, _dp, _dp, _dp, _dp, _dp, _ip]),
            "shim_design_create": (_vp, [_dp, _int, _int, _int, _int, _int, _ip, _cp, _size]),
            "shim_design_free": (ctypes.c_long, [_vp]),
            "shim_design_allocations": (ctypes.c_long, [_vp]),
            "shim_design_size": (ctypes.c_long, [_vp, _int]),
            "shim_design_get": (ctypes.c_long, [_vp, _cp, _dp]),
            "shim_partial_gain": (ctypes.c_long, [_vp, ctypes.c_uint, _dp]),
            "shim_controller_step": (_int, [_vp, _dp, ctypes.POINTER(ctypes.c_uint), _dp]),
            "shim_controller_estimate": (None, [_vp, _dp]),
            "shim_controller_dropouts": (None, [_vp, ctypes.POINTER(ctypes.c_long)]),
            "shim_controller_reset": (None, [_vp]),
            "shim_plant_create": (_vp, [_dp, _d, _int, _dp, _u64, _ip]),
            "shim_plant_free": (ctypes.c_long, [_vp]),
            "shim_plant_outputs": (None, [_vp, _d, _d, _dp]),
            "shim_plant_step": (_int, [_vp, _d, _d]),
            "shim_plant_state": (None, [_vp, _dp]),
            "shim_plant_reset": (None, [_vp]),
            "shim_road_create": (_vp, [_int, _dp, _u64, _size, _dp, _dp, _d, _int, _d, _u64, _ip, _cp, _size]),
            "shim_road_free": (ctypes.c_long, [_vp]),
            "shim_road_outputs": (_int, [_vp, _dp]),
            "shim_road_step": (_int, [_vp]),
            "shim_road_reset": (_int, [_vp]),
            "shim_road_allocations": (ctypes.c_long, [_vp]),
            "shim_road_rate_intensity": (_d, [_d, _d]),
            "shim_generator_create": (_vp, [_u64, ctypes.c_uint, _ip]),
            "shim_generator_free": (None, [_vp]),
            "shim_generator_seek": (None, [_vp, _u64]),
            "shim_generator_index": (_u64, [_vp]),
            "shim_philox4x64_10": (None, [ctypes.POINTER(_u64), ctypes.POINTER(_u64), ctypes.POINTER(_u64)]),
            "shim_of_bits": (None, [_int, _size, _vp, _vp]),
            "shim_generator_fill": (None, [_vp, _int, _size, _vp]),
        }
        for name, (restype, argtypes) in sig.items():
            fn = getattr(lib, name)
            fn.restype = restype
            fn.argtypes = argtypes

    def message(self, status):
        """The core's text for a status code."""
        return self.lib.shim_status_message(status).decode()

    def _check(self, status, detail=b""):
        if status != 0:
            text = detail.decode() if isinstance(detail, bytes) else detail
            raise NativeError(status, text or self.message(status))

    # -- discretization and Riccati --------------------------------------------------------------

    def discretize(self, car, weights, sample_time, doublings=10):
        """F, G1, Z, G, H, Q1, Q12, Q21, Q22 as a dict; car = (ms, mu, ks, cs, kt), weights = rho1..rho4."""
        out = np.zeros(78)
        message = ctypes.create_string_buffer(256)
        status = self.lib.shim_discretize(_ptr(_array(car)), _ptr(_array(weights)), sample_time, doublings,
                                          _ptr(out), message, 256)
        self._check(status, message.value)
        return {"F": out[0:16].reshape(4, 4), "G1": out[16:32].reshape(4, 4), "Z": out[32:48].reshape(4, 4),
                "G": out[48:52], "H": out[52:56], "Q1": out[56:72].reshape(4, 4), "Q12": out[72:76],
                "Q21": out[76], "Q22": out[77]}

    def solve_dare(self, A, B, Q, R, S=None):
        """X of A'XA - X - (A'XB + S)(R + B'XB)^-1(B'XA + S') + Q = 0, and the doubling steps taken."""
        A, B, Q, R = (_array(M) for M in (A, B, Q, R))
        n, p = B.shape
        X = np.zeros((n, n))
        iterations = ctypes.c_int(0)
        S_ptr = _ptr(_array(S)) if S is not None else None
        status = self.lib.shim_solve_dare(n, p, _ptr(A), _ptr(B), _ptr(Q), _ptr(R), S_ptr, _ptr(X),
                                          ctypes.byref(iterations))
        self._check(status)
        return X, iterations.value

    # -- design and controller --------------------------------------------------------------------

    def design(self, parameters, delay_steps, preview_steps, lookahead=1, method="structured", step=None):
        """A :class:`NativeDesign` (design and controller) for the shim's 15 parameters.

        ``method``: how the design's DAREs are solved, one of :data:`METHODS` (sp_design_create_with);
        ``step``: how the controller steps (default: as ``method``; sp_preview_controller_create).
        """
        status = ctypes.c_int(0)
        message = ctypes.create_string_buffer(256)
        step = method if step is None else step
        handle = self.lib.shim_design_create(_ptr(_array(parameters)), delay_steps, preview_steps, lookahead,
                                             METHODS.index(method), METHODS.index(step), ctypes.byref(status),
                                             message, 256)
        self._check(status.value, message.value)
        return NativeDesign(self, handle)

    # -- plant, road, generator --------------------------------------------------------------------

    def plant(self, car, sample_time, delay_steps, sensor_intensity, seed):
        status = ctypes.c_int(0)
        handle = self.lib.shim_plant_create(_ptr(_array(car)), sample_time, delay_steps,
                                            _ptr(_array(sensor_intensity)), seed, ctypes.byref(status))
        self._check(status.value)
        return NativePlant(self, handle)

    def road(self, kind, sample_time, preview_steps, preview_intensity, noise_seed, speed, roughness=0.0,
             road_seed=0, bump_height=0.0, bump_length=1.0, bump_start=0.0, distance=(), height=()):
        status = ctypes.c_int(0)
        message = ctypes.create_string_buffer(256)
        params = _array([speed, roughness, bump_height, bump_length, bump_start])
        distance, height = _array(distance), _array(height)
        handle = self.lib.shim_road_create(ROAD_KINDS[kind], _ptr(params), road_seed, distance.size,
                                           _ptr(distance), _ptr(height), sample_time, preview_steps,
                                           preview_intensity, noise_seed, ctypes.byref(status), message, 256)
        self._check(status.value, message.value)
        return NativeRoad(self, handle)

    def generator(self, seed, stream):
        status = ctypes.c_int(0)
        handle = self.lib.shim_generator_create(seed, stream, ctypes.byref(status))
        self._check(status.value)
        return NativeGenerator(self, handle)

    def philox4x64_10(self, counter, key):
        """Philox4x64-10 of four counter words under two key words, as four ints."""
        c, k, out = (_u64 * 4)(*counter), (_u64 * 2)(*key), (_u64 * 4)()
        self.lib.shim_philox4x64_10(c, k, out)
        return [int(v) for v in out]

    def of_bits(self, kind, words):
        """The core's uniforms ("uniform"), normals ("normal") of uint64 words, or its portable log
        ("log") of float64 values, as float64."""
        words = np.ascontiguousarray(words)
        out = np.empty(words.size)
        self.lib.shim_of_bits({"uniform": 1, "normal": 2, "log": 3}[kind], words.size, words.ctypes.data_as(_vp),
                              out.ctypes.data_as(_vp))
        return out

    def road_rate_intensity(self, roughness, speed):
        return self.lib.shim_road_rate_intensity(roughness, speed)


class _Handle:
    _free = None

    def __init__(self, core, handle):
        self.core, self.lib, self.handle = core, core.lib, handle

    def close(self):
        """Release the native object; returns the allocations still outstanding (0 unless it leaks)."""
        live = getattr(self.lib, self._free)(self.handle)
        self.handle = None
        return live


class NativeDesign(_Handle):
    _free = "shim_design_free"

    @property
    def n(self):
        return self.lib.shim_design_size(self.handle, 0)

    @property
    def m(self):
        return self.lib.shim_design_size(self.handle, 1)

    @property
    def iterations(self):
        """Doubling steps of the control and the filter DARE."""
        return self.lib.shim_design_size(self.handle, 2), self.lib.shim_design_size(self.handle, 3)

    @property
    def method(self):
        """How the design was solved: "structured", or "dense" (asked for, or a 4 x 4 DARE failed)."""
        return METHODS[self.lib.shim_design_size(self.handle, 4)]

    @property
    def step_method(self):
        """How the controller steps: "structured" (the rings) or "dense" (the one-matrix step W)."""
        return METHODS[self.lib.shim_design_size(self.handle, 5)]

    @property
    def allocations(self):
        return self.lib.shim_design_allocations(self.handle)

    def get(self, name):
        n, m = self.n, self.m
        shapes = {"Fa": (n, n), "Ga": (n,), "Ca": (m, n), "Dy": (m,), "Va": (m, m), "Qa": (n, n), "Na": (n,),
                  "force_row": (n,), "Kc": (n,), "Ke": (n, m), "Pc": (n, n), "Pe": (n, n), "W": (n + 1, n + m),
                  "scalars": (5,)}
        out = np.zeros(int(np.prod(shapes[name])))
        count = self.lib.shim_design_get(self.handle, name.encode(), _ptr(out))
        if count != out.size:
            raise KeyError(name)
        return out.reshape(shapes[name])

    @property
    def performance_index(self):
        return float(self.get("scalars")[0])

    def partial_gain(self, mask):
        n = self.n
        out = np.zeros(n * bin(mask).count("1"))
        if self.lib.shim_partial_gain(self.handle, mask, _ptr(out)) < 0:
            raise KeyError(mask)
        return out.reshape(n, -1)

    def step(self, y):
        """Controller step with ya(k); returns (u(k+1), mask of dropped channels)."""
        y = _array(y)
        dropped = ctypes.c_uint(0)
        command = ctypes.c_double(0.0)
        status = self.lib.shim_controller_step(self.handle, _ptr(y), ctypes.byref(dropped), ctypes.byref(command))
        self.core._check(status)
        return command.value, dropped.value

    @property
    def estimate(self):
        out = np.zeros(self.n)
        self.lib.shim_controller_estimate(self.handle, _ptr(out))
        return out

    @property
    def dropouts(self):
        out = (ctypes.c_long * 3)()
        self.lib.shim_controller_dropouts(self.handle, out)
        return list(out)

    def reset(self):
        self.lib.shim_controller_reset(self.handle)


class NativePlant(_Handle):
    _free = "shim_plant_free"

    def outputs(self, command, road_height=0.0):
        out = np.zeros(8)
        self.lib.shim_plant_outputs(self.handle, command, road_height, _ptr(out))
        return out

    def step(self, command, road_rate):
        self.core._check(self.lib.shim_plant_step(self.handle, command, road_rate))

    @property
    def state(self):
        out = np.zeros(6)
        self.lib.shim_plant_state(self.handle, _ptr(out))
        return out[:4], out[4:]

    def reset(self):
        self.lib.shim_plant_reset(self.handle)


class NativeRoad(_Handle):
    _free = "shim_road_free"

    def outputs(self):
        """road_height, road_rate, preview_measurement, eta."""
        out = np.zeros(4)
        self.core._check(self.lib.shim_road_outputs(self.handle, _ptr(out)))
        return out

    def step(self):
        self.core._check(self.lib.shim_road_step(self.handle))

    def reset(self):
        self.core._check(self.lib.shim_road_reset(self.handle))

    @property
    def allocations(self):
        return self.lib.shim_road_allocations(self.handle)


class NativeGenerator(_Handle):
    _free = "shim_generator_free"

    def close(self):
        self.lib.shim_generator_free(self.handle)
        self.handle = None
        return 0

    def _fill(self, kind, count, dtype):
        out = np.zeros(count, dtype=dtype)
        self.lib.shim_generator_fill(self.handle, kind, count, out.ctypes.data_as(_vp))
        return out

    def raw(self, count):
        return [int(v) for v in self._fill(0, count, np.uint64)]

    def uniform(self, count):
        return self._fill(1, count, float)

    def normal(self, count):
        return self._fill(2, count, float)

    @property
    def index(self):
        """The next sample."""
        return int(self.lib.shim_generator_index(self.handle))

    @index.setter
    def index(self, value):
        self.lib.shim_generator_seek(self.handle, value)
