"""The native (C99) core against the Python core, number for number, and against scipy.

The C sources in ``native/src`` are compiled once per session with the project's strict flags and
called through the ctypes shim ``native/shim``. Tolerances (written at each test) are relative to
the norm of the Python quantity unless said otherwise; the two cores differ only in rounding
(summation order, fused operations inside BLAS) and in the Riccati method (doubling in C,
generalized Schur in scipy).
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from suspension_preview.core.controller import PreviewController
from suspension_preview.core.cost import CostWeights, cost_matrices
from suspension_preview.core.discretize import discretize
from suspension_preview.core.lqg import design, performance_index
from suspension_preview.core.plant import OUTPUTS, QuarterCarPlant
from suspension_preview.core.road import (BumpRoad, MeasuredRoad, ProfileEndError, RoadWithLookahead,
                                     heights_from_rates, road_rate_intensity)
from suspension_preview.core.scenario import Scenario
from suspension_preview.core.vehicle import QuarterCar

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("native_core", ROOT / "native" / "shim" / "native_core.py")
native_core = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(native_core)
NativeError = native_core.NativeError
STATUS = native_core.status_codes()

DISC_RTOL = 1e-13    # discretization: same algorithm, same operation order, rounding only
DESIGN_RTOL = 1e-9   # J, Kc, Ke: doubling against generalized Schur
STEP_RTOL = 1e-9     # controller commands and estimates over 1000 steps
SIM_RTOL = 1e-12     # plant and road signals


@pytest.fixture(scope="session")
def core(tmp_path_factory):
    """The native core and shim compiled with gcc -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror."""
    return native_core.NativeCore(native_core.build(tmp_path_factory.mktemp("native")))


def relative_error(ours, reference):
    ours, reference = np.atleast_1d(ours), np.atleast_1d(reference)
    assert ours.shape == reference.shape
    scale = np.max(np.abs(reference))
    return float(np.max(np.abs(ours - reference)) / scale) if scale else float(np.max(np.abs(ours)))


def car_tuple(car):
    return (car.sprung_mass, car.unsprung_mass, car.suspension_stiffness, car.suspension_damping, car.tire_stiffness)


def weights_tuple(w):
    return (w.body_acceleration, w.suspension_travel, w.tire_deflection, w.control_force)


def scenario_with(delay_steps, preview_steps, sample_time=0.01, **changes):
    """The default Scenario with the delay and preview given in samples; ``changes`` by key with ``__`` for
    ``.`` (``vehicle__sprung_mass``), a CostWeights for ``controller__weights``."""
    values = {"controller.sample_time": sample_time, "controller.delay": delay_steps * sample_time,
              "controller.preview": preview_steps * sample_time}
    for name, value in changes.items():
        key = name.replace("__", ".")
        if isinstance(value, CostWeights):
            values.update({f"{key}.{f}": getattr(value, f) for f in
                           ("body_acceleration", "suspension_travel", "tire_deflection", "control_force")})
        else:
            values[key] = value
    return Scenario().replace(values)


def native_design(core, scenario, lookahead=1):
    parameters, l, Np = native_core.design_parameters(scenario)
    return core.design(parameters, l, Np, lookahead)


# --- discretization --------------------------------------------------------------------------

CARS = [
    (QuarterCar(), CostWeights(), 0.01),
    (QuarterCar(suspension_damping=0.0), CostWeights(), 0.01),
    (QuarterCar(400.0, 45.0, 2e4, 1500.0, 2e5), CostWeights(1000.0, 10.0, 50.0, 1e-3), 0.005),
    (QuarterCar(), CostWeights(300.0, 0.0, 0.0, 1.76e-3), 0.02),
    # ||A Ts|| ~ 100: exercises the extra doublings
    (QuarterCar(100.0, 10.0, 12268.0, 2062.0, 52127.0), CostWeights(99.0, 52.0, 9.0, 1e-4), 0.02),
]


@pytest.mark.parametrize("car, weights, ts", CARS)
def test_discretization_equals_python(core, car, weights, ts):
    ours = core.discretize(car_tuple(car), weights_tuple(weights), ts)
    ref = discretize(car, weights, ts)
    for name in ("F", "G1", "Z", "G", "H", "Q1", "Q12", "Q21", "Q22"):
        error = relative_error(ours[name], getattr(ref, name))
        assert error <= DISC_RTOL, f"{name}: relative error {error:.2e} > {DISC_RTOL:.0e}"


def test_discretization_of_the_q34_entry(core):
    """The q34 fix: Q = rho1 ca'ca + diag(rho2, rho3, 0, 0) has q34 = -rho1 cs^2/ms^2 (the paper's
    -rho1 cs/ms^2 is a typo); with Ts -> small, Q1 / Ts -> Q."""
    car, weights, ts = QuarterCar(), CostWeights(), 1e-6
    ours = core.discretize(car_tuple(car), weights_tuple(weights), ts)
    Q, _, _, _ = cost_matrices(car, weights)
    expected = -weights.body_acceleration * car.suspension_damping**2 / car.sprung_mass**2
    assert Q[2, 3] == pytest.approx(expected, rel=1e-15)
    assert ours["Q1"][2, 3] / ts == pytest.approx(expected, rel=1e-4)  # O(||A|| Ts) from the integral


# --- design -------------------------------------------------------------------------------------

# l in {0, 1, 5, 30} x Np in {0, 10, 100}, each with other car, weights, noises, speeds or Ts.
DESIGNS = [
    (0, 0, {}),
    (0, 10, {"vehicle__suspension_damping": 0.0}),
    (0, 100, {"controller__weights": CostWeights(1000.0, 10.0, 50.0, 1e-3), "road__speed": 30.0}),
    (1, 0, {"vehicle__suspension_damping": 0.0, "road__speed": 5.0}),
    (1, 10, {"noise__suspension_travel": 1e-5, "noise__body_acceleration": 1.0, "noise__preview": 1e-6}),
    (1, 100, {"vehicle__suspension_damping": 0.0, "controller__weights": CostWeights(300.0, 2.0, 2.0, 1.76e-3)}),
    (5, 0, {"road__speed": 35.0, "road__iso_class": "E"}),
    (5, 10, {"vehicle__suspension_damping": 0.0, "sample_time": 0.005}),
    (5, 100, {"vehicle__sprung_mass": 400.0, "vehicle__unsprung_mass": 45.0, "vehicle__suspension_stiffness": 2e4,
              "vehicle__tire_stiffness": 2e5}),
    (30, 0, {"vehicle__suspension_damping": 0.0, "noise__body_acceleration": 0.01}),
    (30, 10, {"controller__weights": CostWeights(100.0, 0.0, 0.0, 1e-4), "road__speed": 10.0}),
    (30, 100, {"vehicle__suspension_damping": 0.0, "road__speed": 10.0}),
    (5, 30, {}),  # the paper's design
]


def _scenario_of(l, Np, changes):
    changes = dict(changes)
    ts = changes.pop("sample_time", 0.01)
    return scenario_with(l, Np, sample_time=ts, **changes)


@pytest.mark.parametrize("l, Np, changes", DESIGNS, ids=[f"l{l}-Np{Np}" for l, Np, _ in DESIGNS])
def test_design_equals_python(core, l, Np, changes):
    scenario = _scenario_of(l, Np, changes)
    ref = design(scenario)
    ours = native_design(core, scenario)
    try:
        J = ours.performance_index
        assert abs(J / ref.performance_index - 1.0) <= DESIGN_RTOL, (J, ref.performance_index)
        for name in ("Kc", "Ke"):
            error = relative_error(ours.get(name), getattr(ref, name))
            assert error <= DESIGN_RTOL, f"{name}: relative error {error:.2e}"
        for name in ("Pc", "Pe"):
            error = relative_error(ours.get(name), getattr(ref, name))
            assert error <= 1e-8, f"{name}: relative error {error:.2e}"
        assert ours.get("scalars")[1] == pytest.approx(ref.road_intensity, rel=1e-15)
        control, filter_ = ours.iterations
        assert 1 <= control < 60 and 1 <= filter_ < 60
    finally:
        assert ours.close() == 0, "the design leaked allocations"


@pytest.mark.parametrize("l, Np", [(0, 0), (0, 7), (3, 0), (5, 30)])
def test_augmented_system_equals_python(core, l, Np):
    scenario = scenario_with(l, Np)
    ref = design(scenario).system
    ours = native_design(core, scenario)
    try:
        for name in ("Fa", "Ga", "Ca", "Dy", "Va", "Qa", "Na", "force_row"):
            error = relative_error(ours.get(name), getattr(ref, name))
            assert error <= DISC_RTOL, f"{name}: relative error {error:.2e}"
        _, _, Wa, Ra, force_direct = ours.get("scalars")
        assert Wa == pytest.approx(ref.Wa, rel=1e-15)
        assert Ra == pytest.approx(ref.Ra, rel=DISC_RTOL)
        assert force_direct == ref.force_direct
    finally:
        ours.close()


def _gains_by_scipy(Fa, Ga, Ca, Qa, Ra, Na, W, Va, cross):
    """lqg.lqg_gains, written out for any Ca and Va."""
    G = Ga[:, None]
    Pc = scipy.linalg.solve_discrete_are(Fa, G, Qa, np.array([[Ra]]), s=Na[:, None] if cross else None)
    PcGa = Pc @ G
    Kc = (PcGa.T @ Fa + Na[None, :]).ravel() / (Ra + (G.T @ PcGa).item())
    Pe = scipy.linalg.solve_discrete_are(Fa.T, Ca.T, W, Va)
    PeCt = Pe @ Ca.T
    Ke = Fa @ scipy.linalg.solve(Ca @ PeCt + Va, PeCt.T, assume_a="pos").T
    return Kc, Ke, Pc, Pe


@pytest.mark.parametrize("l, changes", [(0, {}), (5, {}), (30, {"vehicle__suspension_damping": 0.0}),
                                        (1, {"road__speed": 10.0, "noise__body_acceleration": 0.01})])
def test_without_lookahead_sensor_equals_scipy(core, l, changes):
    """lookahead = 0: the Np = 0 augmented system of Python with the look-ahead row removed from Ca,
    Dy and Va, both DAREs by scipy, J of eq. 51; to 1e-9."""
    scenario = scenario_with(l, 0, **changes)
    s = design(scenario).system
    Ca, Va = s.Ca[:2], s.Va[:2, :2]
    Kc, Ke, Pc, Pe = _gains_by_scipy(s.Fa, s.Ga, Ca, s.Qa, s.Ra, s.Na, s.process_noise, Va, cross=l == 0)
    J = performance_index(s, Kc, Pc, Pe)
    ours = native_design(core, scenario, lookahead=0)
    try:
        assert ours.m == 2
        assert relative_error(ours.get("Ca"), Ca) <= DISC_RTOL
        assert relative_error(ours.get("Dy"), s.Dy[:2]) <= DISC_RTOL
        assert relative_error(ours.get("Va"), Va) <= 1e-15
        assert abs(ours.performance_index / J - 1.0) <= DESIGN_RTOL, (ours.performance_index, J)
        assert relative_error(ours.get("Kc"), Kc) <= DESIGN_RTOL
        assert relative_error(ours.get("Ke"), Ke) <= DESIGN_RTOL
        # The road is pure process noise to this controller: its estimate of w1(k) gets no gain.
        assert np.all(ours.get("Ke")[-1] == 0.0)
    finally:
        ours.close()


def test_without_lookahead_sensor_costs_more(core):
    """Without the sensor that reads w1(k) the index can only be worse than with it (same l, Np = 0)."""
    scenario = scenario_with(5, 0)
    with_sensor, without = native_design(core, scenario, 1), native_design(core, scenario, 0)
    try:
        assert without.performance_index > with_sensor.performance_index * (1.0 + 1e-6)
    finally:
        with_sensor.close()
        without.close()


# --- Riccati solver on its own ----------------------------------------------------------------

@pytest.mark.parametrize("n, p, seed, cross", [(6, 1, 0, False), (12, 3, 1, False), (9, 2, 2, True),
                                               (40, 1, 3, True)])
def test_riccati_equals_scipy_on_random_systems(core, n, p, seed, cross):
    """Random systems with eigenvalues up to 1.2 in modulus (unstable modes to stabilize); the
    stabilizing solution to 1e-10 relative, and the residual of the equation near rounding."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 1.2 / max(abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((n, p))
    C = rng.standard_normal((n, n))
    Q = C @ C.T / n
    R = np.eye(p) + 0.1 * np.ones((p, p))
    S = 0.1 * rng.standard_normal((n, p)) if cross else None
    X, iterations = core.solve_dare(A, B, Q, R, S)
    ref = scipy.linalg.solve_discrete_are(A, B, Q, R, s=S)
    assert relative_error(X, ref) <= 1e-10
    Sx = np.zeros((n, p)) if S is None else S
    K = np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A + Sx.T)
    residual = A.T @ X @ A - X - (A.T @ X @ B + Sx) @ K + Q
    assert np.max(np.abs(residual)) <= 1e-10 * np.max(np.abs(X))
    assert max(abs(np.linalg.eigvals(A - B @ K))) < 1.0
    assert 1 <= iterations < 60


def test_riccati_reports_an_unstabilizable_system(core):
    """A mode at 1 that the input cannot reach and the cost sees: no stabilizing solution, so the
    doubling runs into its cap and says so (never aborts)."""
    A = np.diag([1.0, 0.5])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(NativeError) as info:
        core.solve_dare(A, B, np.eye(2), np.eye(1))
    assert info.value.status == STATUS["SP_ERROR_RICCATI_NOT_CONVERGED"]


@pytest.mark.parametrize("R, status", [(np.array([[0.0]]), "SP_ERROR_NOT_POSITIVE_DEFINITE"),
                                       (np.array([[np.nan]]), "SP_ERROR_NOT_FINITE")])
def test_riccati_rejects_bad_weights(core, R, status):
    with pytest.raises(NativeError) as info:
        core.solve_dare(np.eye(2) * 0.5, np.ones((2, 1)), np.eye(2), R)
    assert info.value.status == STATUS[status]


# --- bad design inputs ------------------------------------------------------------------------

def _parameters(**changes):
    names = ["ms", "mu", "ks", "cs", "kt", "rho1", "rho2", "rho3", "rho4", "ts", "roughness", "speed", "rv1", "rv2",
             "reta"]
    values, _, _ = native_core.design_parameters(Scenario())
    for key, value in changes.items():
        values[names.index(key)] = value
    return values


@pytest.mark.parametrize("changes, steps, status, message", [
    ({"ms": -250.0}, (5, 30, 1), "SP_ERROR_NOT_POSITIVE", r"^sprung_mass must be > 0, got -250$"),
    ({"ts": math.nan}, (5, 30, 1), "SP_ERROR_NOT_FINITE", r"^sample_time must be finite, got nan$"),
    ({"rho4": 0.0}, (5, 30, 1), "SP_ERROR_NOT_POSITIVE", r"^weights\.control_force must be > 0, got 0$"),
    ({"rho2": -1.0}, (5, 30, 1), "SP_ERROR_NEGATIVE", r"^weights\.suspension_travel must be >= 0, got -1$"),
    ({"rv2": 0.0}, (5, 30, 1), "SP_ERROR_NOT_POSITIVE", r"^noise\.body_acceleration must be > 0, got 0$"),
    ({"kt": math.inf}, (5, 30, 1), "SP_ERROR_NOT_FINITE", r"^tire_stiffness must be finite, got inf$"),
    ({}, (-1, 30, 1), "SP_ERROR_SIZE", r"^delay_steps is out of range, got -1$"),
    ({}, (5, 2001, 1), "SP_ERROR_SIZE", r"^preview_steps is out of range, got 2001$"),
    ({}, (5, 10, 0), "SP_ERROR_LOOKAHEAD", r"^preview_steps must be 0 for a controller without a look-ahead"),
])
def test_bad_design_inputs_name_the_parameter(core, changes, steps, status, message):
    with pytest.raises(NativeError, match=message.replace("^", r"status \d+: ", 1)) as info:
        core.design(_parameters(**changes), *steps)
    assert info.value.status == STATUS[status]


def test_every_status_has_its_own_message(core):
    messages = [core.message(code) for code in STATUS.values()]
    assert all(messages) and len(set(messages)) == len(messages)
    assert core.message(len(STATUS)) == "unknown status"
    assert core.message(-1) == "unknown status"


# --- controller step ----------------------------------------------------------------------------

def _w_matrix(d):
    """[xh(k+1); u(k+1)] = W [xh(k); ya(k)] of PreviewController, built here from the design."""
    s, Kc, Ke = d.system, d.Kc, d.Ke
    M = s.Fa - np.outer(s.Ga, Kc) - Ke @ (s.Ca - np.outer(s.Dy, Kc))
    return np.vstack([np.hstack([M, Ke]), np.hstack([-Kc @ M, -Kc @ Ke])[None, :]])


def _measurements(seed, steps):
    """Seeded inputs of the size of real ones (m, m/s^2, m/s); 15 % of the steps lose a random
    non-empty subset of channels (all seven subsets occur)."""
    rng = np.random.default_rng(seed)
    y = rng.standard_normal((steps, 3)) * np.array([0.01, 1.0, 0.1])
    lost = rng.random(steps) < 0.15
    masks = rng.integers(1, 8, size=steps)
    for k in np.flatnonzero(lost):
        for c in range(3):
            if masks[k] & (1 << c):
                y[k, c] = np.nan
    return y


@pytest.mark.parametrize("l, Np", [(5, 30), (0, 10), (0, 0), (30, 100)])
def test_controller_step_equals_python(core, l, Np):
    d = design(scenario_with(l, Np))
    ref = PreviewController(d)
    ours = native_design(core, d.scenario)
    y = _measurements(l + 100 * Np, 1000)
    try:
        assert relative_error(ours.get("W"), _w_matrix(d)) <= DESIGN_RTOL
        s = d.system
        for mask in range(1, 7):
            rows = [c for c in range(3) if mask & (1 << c)]
            Cs = s.Ca[rows]
            PeCt = d.Pe @ Cs.T
            gain = s.Fa @ np.linalg.solve(Cs @ PeCt + s.Va[np.ix_(rows, rows)], PeCt.T).T
            assert relative_error(ours.partial_gain(mask), gain) <= DESIGN_RTOL, mask
        allocations = ours.allocations
        commands, expected, dropped = [], [], []
        for k in range(1000):
            names = ref.step(*y[k])
            u, mask = ours.step(y[k])
            commands.append(u)
            expected.append(ref.command)
            dropped.append((mask, sum(1 << i for i, name in enumerate(("measured_suspension_travel",
                                                                       "measured_body_acceleration",
                                                                       "preview_measurement")) if name in names)))
        assert ours.allocations == allocations, "a controller step allocated"
        assert all(a == b for a, b in dropped)
        assert any(a for a, _ in dropped) and len({a for a, _ in dropped}) == 8
        assert ours.dropouts == ref.dropouts
        assert relative_error(np.array(commands), np.array(expected)) <= STEP_RTOL
        assert relative_error(ours.estimate, ref.estimate) <= STEP_RTOL
        ours.reset()
        assert not ours.estimate.any() and ours.dropouts == [0, 0, 0]
    finally:
        assert ours.close() == 0


def test_controller_step_without_lookahead_sensor(core):
    """lookahead = 0 takes two channels; with none lost it is W [xh; y]; a lost channel uses the
    predictor gain of the other one, computed here."""
    scenario = scenario_with(5, 0)
    s = design(scenario).system
    ours = native_design(core, scenario, lookahead=0)
    try:
        W, Fa, Pe = ours.get("W"), ours.get("Fa"), ours.get("Pe")
        n = ours.n
        assert W.shape == (n + 1, n + 2)
        z = np.zeros(n + 2)
        for y in ([0.01, 0.5], [-0.02, 0.3], [0.005, -1.0]):
            u, mask = ours.step(y)
            z[n:] = y
            z[:n + 1] = W @ z
            assert mask == 0
            assert u == pytest.approx(z[n], rel=STEP_RTOL, abs=1e-12)
            assert relative_error(ours.estimate, z[:n]) <= STEP_RTOL
        Cs = s.Ca[[0]]
        gain = Fa @ Pe @ Cs.T / (Cs @ Pe @ Cs.T + s.Va[0, 0])
        assert relative_error(ours.partial_gain(1), gain) <= DESIGN_RTOL
        with pytest.raises(KeyError):
            ours.partial_gain(4)  # no third channel
        _, mask = ours.step([0.01, np.nan])
        assert mask == 2 and ours.dropouts == [0, 1, 0]
    finally:
        ours.close()


# --- plant ------------------------------------------------------------------------------------

TRUTH = [i for i, name in enumerate(OUTPUTS) if not name.startswith("measured_")]
MEASURED = [OUTPUTS.index("measured_suspension_travel"), OUTPUTS.index("measured_body_acceleration")]


@pytest.mark.parametrize("l, car", [(0, QuarterCar()), (3, QuarterCar()), (7, QuarterCar(suspension_damping=0.0))])
def test_plant_equals_python(core, l, car):
    """Deterministic commands over the bump road: the truth to 1e-12 relative to each signal's
    peak; the sensors as truth plus each core's own draws (measured - noise)."""
    ts, rv, seed = 0.01, (4.76e-4, 0.25), 2
    heights, rates = BumpRoad(0.1, 5.0, 10.0, 0.5).samples(ts, 400)
    commands = 800.0 * np.sin(np.arange(400) / 7.0)
    ref = QuarterCarPlant(car, ts, l * ts, rv, noise_seed=seed)
    ours = core.plant(car_tuple(car), ts, l, rv, seed)
    sensor = core.generator(seed, 1)
    scale = np.sqrt(np.array(rv) / ts)
    got, want, noise, draws = [], [], [], []
    try:
        for k in range(400):
            p = ref.outputs(commands[k], heights[k])
            want.append([p[name] for name in OUTPUTS])
            got.append(ours.outputs(commands[k], heights[k]))
            noise.append((np.array(want[-1])[MEASURED] - ref.noise, got[-1][MEASURED] - ours.state[1]))
            draws.append((ours.state[1], sensor.normal(2) * scale))
            ref.step(commands[k], rates[k])
            ours.step(commands[k], rates[k])
        got, want = np.array(got), np.array(want)
        for i in TRUTH:
            assert relative_error(got[:, i], want[:, i]) <= SIM_RTOL, OUTPUTS[i]
        py_clean, c_clean = map(np.array, zip(*noise))
        assert relative_error(c_clean[:, 0], py_clean[:, 0]) <= SIM_RTOL
        assert relative_error(c_clean[:, 1], py_clean[:, 1]) <= SIM_RTOL
        ours_noise, generator_noise = map(np.array, zip(*draws))
        assert np.array_equal(ours_noise, generator_noise)  # stream 1 of the seed, R/Ts variance
        assert relative_error(ours.state[0], ref.state) <= SIM_RTOL
    finally:
        sensor.close()
        assert ours.close() == 0


def test_plant_without_sensor_noise_equals_python_truth(core):
    """Zero sensor intensities (allowed in C): the measured channels are the truth."""
    car, ts = QuarterCar(), 0.01
    ours = core.plant(car_tuple(car), ts, 2, (0.0, 0.0), 5)
    try:
        for k in range(50):
            ours.step(100.0 * (k % 3), 0.05)
            out = ours.outputs(10.0, 0.01)
            assert out[MEASURED[0]] == out[OUTPUTS.index("suspension_travel")]
            assert out[MEASURED[1]] == out[OUTPUTS.index("body_acceleration")]
    finally:
        ours.close()


def test_plant_rejects_non_finite_inputs_and_stays(core):
    ours = core.plant(car_tuple(QuarterCar()), 0.01, 1, (4.76e-4, 0.25), 2)
    try:
        ours.step(100.0, 0.1)
        before = ours.state
        for command, rate in ((np.nan, 0.0), (0.0, np.inf)):
            with pytest.raises(NativeError) as info:
                ours.step(command, rate)
            assert info.value.status == STATUS["SP_ERROR_INPUT_NOT_FINITE"]
        after = ours.state
        assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])
        ours.reset()
        assert not ours.state[0].any()
    finally:
        ours.close()


# --- road -----------------------------------------------------------------------------------

@pytest.mark.parametrize("Np", [0, 10, 60])
def test_bump_road_equals_python(core, Np):
    """Heights, rates and the look-ahead reading without its noise (Python's minus its eta, C's
    with R_eta = 0), to 1e-12 relative to each signal's peak."""
    ts, bump = 0.01, BumpRoad(0.1, 5.0, 10.0, 1.0)
    ref = RoadWithLookahead(bump, ts, Np * ts, preview_intensity=5.06e-4, noise_seed=2)
    ours = core.road("bump", ts, Np, 0.0, 2, speed=10.0, bump_height=0.1, bump_length=5.0, bump_start=1.0)
    got, want = [], []
    try:
        for _ in range(300):
            r = ref.outputs()
            want.append([r["road_height"], r["road_rate"], r["preview_measurement"] - ref.eta])
            got.append(ours.outputs()[:3])
            ref.step()
            ours.step()
        got, want = np.array(got), np.array(want)
        for i in range(3):
            assert relative_error(got[:, i], want[:, i]) <= SIM_RTOL, i
        assert np.max(want[:, 0]) == pytest.approx(0.1, rel=1e-3)  # the bump was crossed
    finally:
        assert ours.close() == 0


def test_look_ahead_noise_is_the_preview_stream(core):
    """yw(k) - w1(k + Np) = eta(k) = sqrt(R_eta/Ts) times the normals of stream 2 of the seed."""
    ts, Np, reta, seed = 0.01, 5, 5.06e-4, 9
    ours = core.road("bump", ts, Np, reta, seed, speed=10.0, bump_height=0.1, bump_length=5.0, bump_start=0.0)
    quiet = core.road("bump", ts, Np, 0.0, seed, speed=10.0, bump_height=0.1, bump_length=5.0, bump_start=0.0)
    stream = core.generator(seed, 2)
    try:
        eta = []
        for _ in range(100):
            out, clean = ours.outputs(), quiet.outputs()
            eta.append(out[3])
            assert out[2] == clean[2] + out[3]  # yw(k) = w1(k + Np) + eta(k), one rounding
            ours.step()
            quiet.step()
        assert np.array_equal(np.array(eta), stream.normal(100) * math.sqrt(reta / ts))
    finally:
        stream.close()
        ours.close()
        quiet.close()


def _profile():
    """A non-uniform table: 120 rows, spacing 0.05 to 0.3 m, starting at 2 m."""
    rng = np.random.default_rng(11)
    distance = 2.0 + np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.3, 119))])
    return distance, 0.02 * rng.standard_normal(120)


@pytest.mark.parametrize("source", ["synthetic", "sample_profile.csv"])
def test_measured_road_equals_python_to_its_end(core, source):
    """Interpolated heights and rates to 1e-12; both cores run out of profile at the same step."""
    ts, Np, speed = 0.01, 20, 20.0
    if source == "synthetic":
        distance, height = _profile()
        profile = MeasuredRoad(tuple(distance), tuple(height), speed)
    else:
        profile = MeasuredRoad.from_csv(ROOT / "scenarios" / "profiles" / source, speed)
        distance, height = np.array(profile.distance), np.array(profile.height)
    ref = RoadWithLookahead(profile, ts, Np * ts, preview_intensity=5.06e-4, noise_seed=2)
    ours = core.road("measured", ts, Np, 0.0, 2, speed=speed, distance=distance, height=height)
    got, want, ended = [], [], None
    try:
        for k in range(100000):
            r = ref.outputs()
            want.append([r["road_height"], r["road_rate"], r["preview_measurement"] - ref.eta])
            got.append(ours.outputs()[:3])
            try:
                ref.step()
            except ProfileEndError:
                ended = k
                break
            ours.step()
        assert ended is not None
        with pytest.raises(NativeError) as info:
            ours.step()
        assert info.value.status == STATUS["SP_ERROR_PROFILE_END"]
        got, want = np.array(got), np.array(want)
        for i in range(3):
            assert relative_error(got[:, i], want[:, i]) <= SIM_RTOL, i
        assert ours.outputs()[:3] == pytest.approx(got[-1])  # a failed step changes nothing
    finally:
        assert ours.close() == 0


def test_measured_road_too_short_and_invalid(core):
    with pytest.raises(NativeError) as info:
        core.road("measured", 0.01, 50, 0.0, 2, speed=20.0, distance=[0.0, 5.0], height=[0.0, 0.1])
    assert info.value.status == STATUS["SP_ERROR_PROFILE_END"]
    with pytest.raises(NativeError, match=r"road profile must hold finite numbers only; row 2$"):
        core.road("measured", 0.01, 0, 0.0, 2, speed=20.0, distance=[0.0, np.nan], height=[0.0, 0.1])
    with pytest.raises(NativeError, match=r"road profile distance must increase strictly; row 3$") as info:
        core.road("measured", 0.01, 0, 0.0, 2, speed=20.0, distance=[0.0, 1.0, 1.0], height=[0.0, 0.1, 0.2])
    assert info.value.status == STATUS["SP_ERROR_PROFILE_INVALID"]


@pytest.mark.parametrize("Np", [0, 30])
def test_random_road_is_its_stream_and_its_sum(core, Np):
    """w1(k) = sqrt(Rw/Ts) times the normals of stream 0 of road.seed (the draws are the core's own);
    z0 = heights_from_rates(w1) of road.py to 1e-12; yw(k) = w1(k + Np) + eta(k); reset restarts."""
    ts, roughness, speed, seed, steps = 0.01, 256e-6, 20.0, 4, 500
    ours = core.road("random", ts, Np, 5.06e-4, 3, speed=speed, roughness=roughness, road_seed=seed)
    stream = core.generator(seed, 0)
    try:
        rates = stream.normal(steps + Np) * math.sqrt(road_rate_intensity(roughness, speed) / ts)
        outputs = []
        for _ in range(steps):
            outputs.append(ours.outputs())
            ours.step()
        outputs = np.array(outputs)
        assert relative_error(outputs[:, 1], rates[:steps]) <= 1e-15
        assert relative_error(outputs[:, 0], heights_from_rates(rates[:steps - 1], ts)) <= SIM_RTOL
        assert relative_error(outputs[:, 2], rates[Np:Np + steps] + outputs[:, 3]) <= 1e-15
        allocations = ours.allocations
        ours.reset()
        assert np.array_equal(ours.outputs(), outputs[0])
        assert ours.allocations == allocations
    finally:
        stream.close()
        assert ours.close() == 0


@pytest.mark.parametrize("roughness, speed", [(256e-6, 20.0), (16e-6, 3.5), (262144e-6, 41.0)])
def test_road_rate_intensity_equals_python(core, roughness, speed):
    assert core.road_rate_intensity(roughness, speed) == pytest.approx(road_rate_intensity(roughness, speed),
                                                                        rel=1e-15)
