"""Every parameter's rule closes its holes: the bounds are physical, named with their units, and
nothing the rules accept gives a non-finite number.

* Seeds are whole numbers from 0 to 2^31 - 1, the range an FMI 2.0 Integer stores exactly: a
  larger one used to alias (2^32 + 1 ran as 1) or to fail inside the FMU with partial results.
* Every Number rule has a lower and an upper bound; designs and batched simulations at the corners
  of the accepted box (each parameter at either bound, the others at the paper's values, and the
  fastest and slowest cars against the shortest and longest sample time) are finite.
* The bound messages carry the schema's unit (``controller.delay must be <= 10 s, got 50 s``).
"""

import math

import numpy as np
import pytest

from suspension_preview import Scenario, design, simulate
from suspension_preview.common.errors import ParameterError, check_seed
from suspension_preview.core.scenario import PARAMETERS, ControllerSettings, flatten
from suspension_preview.core.schema import Number, Seed

NUMBERS = {k: p for k, p in PARAMETERS.items() if isinstance(p.rule, Number)}
SEEDS = [k for k, p in PARAMETERS.items() if isinstance(p.rule, Seed)]
MAX_SEED = 2**31 - 1  # the largest FMI 2.0 Integer
SIGNALS = ("body_acceleration", "suspension_travel", "tire_deflection", "control_force")


# --- seeds --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("key", SEEDS)
@pytest.mark.parametrize("seed", [0, 1, MAX_SEED, np.int64(MAX_SEED), 7.0])
def test_a_seed_from_0_to_2_31_minus_1_is_accepted(key, seed):
    stored = flatten(Scenario().replace({key: seed}))[key]
    assert stored == int(seed) and type(stored) is int
    assert check_seed(key, seed) == int(seed)


@pytest.mark.parametrize("key", SEEDS)
@pytest.mark.parametrize("seed", [2**31, 2**32 + 1, 2**32, -1, True, 1.5, math.nan, "1"])
def test_a_seed_outside_0_to_2_31_minus_1_is_refused(key, seed):
    with pytest.raises(ParameterError) as info:
        Scenario().replace({key: seed})
    assert str(info.value) == f"{key} must be a whole number from 0 to 2147483647, got {seed!r}"


def test_seed_2_32_plus_1_no_longer_runs_as_seed_1():
    """The aliasing of the finding: 4294967297 is refused, not turned into 1 on its way into an FMU."""
    with pytest.raises(ParameterError, match=r"^road\.seed must be a whole number from 0 to 2147483647, got "
                                             r"4294967297$"):
        Scenario().replace({"road.seed": 4294967297})


# --- bounds and units ------------------------------------------------------------------------------

def test_every_number_rule_has_a_lower_and_an_upper_bound():
    unbounded = [k for k, p in NUMBERS.items() if not (math.isfinite(p.rule.minimum) and math.isfinite(p.rule.maximum))]
    # The measurement ranges are thresholds (a reading beyond one is a dropout): they divide nothing.
    assert unbounded == [k for k in NUMBERS if k.startswith("controller.measurement_range.")]


def test_the_finding_values_are_refused_with_units():
    cases = [(lambda: ControllerSettings(delay=50), "controller.delay must be <= 10 s, got 50 s"),
             (lambda: Scenario().replace({"vehicle.sprung_mass": 1e-300}),
              "vehicle.sprung_mass must be >= 10 kg, got 1e-300 kg"),
             (lambda: Scenario().replace({"controller.weights.control_force": 0.0}),
              "controller.weights.control_force must be >= 1e-12 1/N2, got 0 1/N2")]
    for make, message in cases:
        with pytest.raises(ParameterError) as info:
            make()
        assert str(info.value) == message


@pytest.mark.parametrize("key", NUMBERS)
def test_a_bound_message_names_the_unit_of_the_fmu_variable(key):
    """Below the lower bound and above the upper one, through the scenario: both numbers carry the unit
    (none for a dimensionless value), written without a trailing ".0"."""
    p = NUMBERS[key]
    unit = "" if p.unit in (None, "1") else " " + p.unit
    for bound, outside, op in ((p.rule.minimum, -1e300, ">" if p.rule.strict else ">="), (p.rule.maximum, 1e300, "<=")):
        if not math.isfinite(bound):
            continue
        with pytest.raises(ParameterError) as info:
            Scenario().replace({key: outside})
        written = repr(float(bound)).removesuffix(".0")
        assert str(info.value) == f"{key} must be {op} {written}{unit}, got {outside!r}{unit}"


# --- corners of the accepted box ---------------------------------------------------------------------

def _finite_design_and_run(values):
    """Design ``values`` (2 samples of delay and 3 of preview unless given) and simulate 20 samples of two
    runs; assert that the gains, the DARE solutions, J and every simulated signal are finite."""
    ts = values.get("controller.sample_time", PARAMETERS["controller.sample_time"].default)
    sc = Scenario().replace({"controller.delay": 2 * ts, "controller.preview": 3 * ts, "simulation.duration": 20 * ts,
                             **values})
    d = design(sc)
    for name in ("Kc", "Ke", "Pc", "Pe", "performance_index"):
        assert np.all(np.isfinite(getattr(d, name))), (values, name)
    runs = simulate(d, steps=20, road_seeds=[1, 2], noise_seeds=[3, 4])
    for name in SIGNALS:
        assert np.all(np.isfinite(runs[name])), (values, name)


_CORNER_KEYS = [k for k in NUMBERS if k != "simulation.duration" and not k.startswith("controller.measurement_range.")]
_LONG = {"controller.delay", "controller.preview", "plant.delay"}  # lengths of time on the sample grid


@pytest.mark.parametrize("end", ["minimum", "maximum"])
@pytest.mark.parametrize("key", _CORNER_KEYS)
def test_each_parameter_at_either_bound_designs_and_runs_finite(key, end):
    """The others at the paper's values; a bump parameter on the bump road; a 10 s delay or preview on a
    1 s grid (on the 0.01 s grid it would break the augmented-state limit, a rule of its own)."""
    values = {key: getattr(NUMBERS[key].rule, end)}
    if key.startswith("road.bump"):
        values["road.profile"] = "bump"
    if key in _LONG:
        values.update({"controller.sample_time": 1.0, "controller.delay": 0.0, "controller.preview": 0.0,
                       key: values[key]})
    _finite_design_and_run(values)


#: The fastest car (light, stiff, heavily damped wheel) and the slowest one (heavy, soft, undamped).
FASTEST = {"vehicle.sprung_mass": 10.0, "vehicle.unsprung_mass": 1.0, "vehicle.suspension_stiffness": 1e7,
           "vehicle.suspension_damping": 1e6, "vehicle.tire_stiffness": 1e7}
SLOWEST = {"vehicle.sprung_mass": 1e4, "vehicle.unsprung_mass": 2e3, "vehicle.suspension_stiffness": 100.0,
           "vehicle.suspension_damping": 0.0, "vehicle.tire_stiffness": 1e4}


@pytest.mark.parametrize("car", [FASTEST, dict(FASTEST, **{"vehicle.suspension_damping": 0.0}), SLOWEST],
                         ids=["fastest", "fastest-undamped", "slowest"])
@pytest.mark.parametrize("end", ["minimum", "maximum"])
@pytest.mark.parametrize("steps", [(0, 0), (2, 3)], ids=["no-delay", "delay-preview"])
def test_the_fastest_and_slowest_cars_at_either_sample_time_design_and_run_finite(car, end, steps):
    """The dynamics fastest against the longest sample time (1 s against a 3 kHz wheel hop) and slowest
    against the shortest (10 us against a 0.1 Hz body mode), with and without delay and preview."""
    ts = getattr(NUMBERS["controller.sample_time"].rule, end)
    for road in ({}, {"road.speed": 0.1, "road.roughness": 1e-7}, {"road.speed": 100.0, "road.roughness": 1.0}):
        _finite_design_and_run({**car, **road, "controller.sample_time": ts, "controller.delay": steps[0] * ts,
                                "controller.preview": steps[1] * ts})


#: A light, stiff car whose body acceleration weighs 1e24 times its force: neither the car's 4 x 4 control
#: DARE nor the dense one has a solution in floating point.
NO_DESIGN = {"vehicle.sprung_mass": 10.0, "vehicle.suspension_stiffness": 1e7,
             "controller.weights.body_acceleration": 1e12, "controller.weights.control_force": 1e-12,
             "controller.delay": 0.02, "controller.preview": 0.03}


@pytest.mark.parametrize("method", ["structured", "dense"])
def test_a_corner_without_a_stabilizing_design_is_refused_in_one_line(method):
    """Accepted values that together leave a DARE without a solution in floating point are refused with
    one line, not a scipy traceback or NaN, by either design method."""
    from suspension_preview.common.errors import DesignError

    with pytest.raises(DesignError) as info:
        design(Scenario().replace(NO_DESIGN), method=method)
    text = str(info.value)
    assert text.startswith("no design for these parameters: the control Riccati equation has no stabilizing "
                           "solution in floating point (scipy: ") and "\n" not in text


def test_a_corner_the_dense_design_refused_is_designed():
    """The fastest car with sensors of almost no noise at a long sample time: the dense filter DARE
    (n = 10) fails in floating point, the car's 4 x 4 one does not; the design it gives solves the
    dense DAREs to 1e-14 and its J of eq. 51 is the closed loop's: 1e-9 by the dense analysis (the 2n x 2n
    Lyapunov equation, independent of the structure), 1e-8 by the structured one, whose recursions lose a digit
    more at this corner (sensor noises of 1e-12: measured 2.2e-9, the dense 3.7e-10)."""
    from suspension_preview.simulation.analysis import analyze
    from suspension_preview.common.errors import DesignError

    corner = Scenario().replace({**FASTEST, "noise.suspension_travel": 1e-12, "noise.body_acceleration": 1e-12,
                                 "noise.preview": 1e-12, "controller.sample_time": 0.1, "controller.delay": 0.2,
                                 "controller.preview": 0.3, "simulation.duration": 1.0})
    with pytest.raises(DesignError, match="the filter Riccati equation has no stabilizing solution"):
        design(corner, method="dense")
    d = design(corner)
    assert d.method == "structured"
    s, Pe = d.system, d.Pe
    gain = s.Fa @ Pe @ s.Ca.T
    residual = s.Fa @ Pe @ s.Fa.T + s.process_noise - gain @ np.linalg.solve(s.Ca @ Pe @ s.Ca.T + s.Va, gain.T) - Pe
    assert np.abs(residual).max() <= 1e-14 * np.abs(Pe).max()
    dense, structured = analyze(d, method="dense"), analyze(d)
    assert dense.stable and abs(dense.performance_index / d.performance_index - 1.0) <= 1e-9
    assert structured.stable and abs(structured.performance_index / d.performance_index - 1.0) <= 1e-8


# --- the command line ------------------------------------------------------------------------------

CLI_CASES = [
    ("[controller]\ndelay = 50.0\n", "s.toml: controller.delay must be <= 10 s, got 50 s"),
    ("[vehicle]\nsprung_mass = 1e-300\n", "s.toml: vehicle.sprung_mass must be >= 10 kg, got 1e-300 kg"),
    ("[road]\nseed = 4294967297\n", "s.toml: road.seed must be a whole number from 0 to 2147483647, got 4294967297"),
    ("[noise]\nseed = 2147483648\n", "s.toml: noise.seed must be a whole number from 0 to 2147483647, got 2147483648"),
    ("[vehicle]\nsprung_mass = 10000.000000000002\n",
     "s.toml: vehicle.sprung_mass must be <= 10000 kg, got 10000.000000000002 kg"),
    ("[controller]\nweights = { body_acceleration = 1e13 }\n",
     "s.toml: controller.weights.body_acceleration must be <= 1000000000000 s4/m2, got 10000000000000 s4/m2"),
    ("[vehicle]\nsprung_mass = 10.0\nsuspension_stiffness = 1e7\n"
     "[controller]\ndelay = 0.02\npreview = 0.03\nweights = { body_acceleration = 1e12, control_force = 1e-12 }\n",
     "no design for these parameters: the control Riccati equation has no stabilizing solution in floating point"),
]


@pytest.mark.parametrize("text, message", CLI_CASES)
def test_the_command_line_refuses_in_one_line_with_units(tmp_path, monkeypatch, capsys, text, message):
    from suspension_preview.commands.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(text)
    assert main(["design", "s.toml"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert message in err, err
