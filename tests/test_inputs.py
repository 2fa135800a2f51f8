"""Bad input: every rule names the parameter, the value and the rule."""

import pytest

from suspension_preview.common.errors import ParameterError, ScenarioError
from suspension_preview.core.cost import CostWeights
from suspension_preview.core.scenario import (ControllerSettings, NoiseSettings, PlantSettings, RoadSettings, Scenario,
                                         load_scenario)
from suspension_preview.core.vehicle import QuarterCar

BAD = [
    (lambda: QuarterCar(sprung_mass=-250.0), r"^vehicle\.sprung_mass must be >= 10 kg, got -250 kg$"),
    (lambda: QuarterCar(unsprung_mass=0.0), r"^vehicle\.unsprung_mass must be >= 1 kg, got 0 kg$"),
    (lambda: QuarterCar(suspension_stiffness=-1.0), r"^vehicle\.suspension_stiffness must be >= 100 N/m, got -1 N/m$"),
    (lambda: QuarterCar(tire_stiffness=0), r"^vehicle\.tire_stiffness must be >= 10000 N/m, got 0 N/m$"),
    (lambda: QuarterCar(suspension_damping=-5.0), r"^vehicle\.suspension_damping must be >= 0 N\.s/m, got -5 N\.s/m$"),
    (lambda: QuarterCar(sprung_mass=float("nan")), r"^vehicle\.sprung_mass must be finite, got nan$"),
    (lambda: ControllerSettings(sample_time=0.0), r"^controller\.sample_time must be >= 0\.0001 s, got 0 s$"),
    (lambda: ControllerSettings(delay=-0.01), r"^controller\.delay must be >= 0 s, got -0\.01 s$"),
    (lambda: ControllerSettings(preview=-0.1), r"^controller\.preview must be >= 0 s, got -0\.1 s$"),
    (lambda: ControllerSettings(delay=0.055),
     r"^controller\.delay must be a whole number of samples of sample_time=0\.01 s, got 0\.055 s \(5\.5\d* samples\)$"),
    (lambda: ControllerSettings(preview=0.305), r"^controller\.preview must be a whole number of samples"),
    (lambda: ControllerSettings(lookahead=False),
     r"^controller\.preview must be 0 when controller\.lookahead = false \(no look-ahead sensor\), got 0\.3 s$"),
    (lambda: ControllerSettings(lookahead=1), r"^controller\.lookahead must be true or false, got 1$"),
    (lambda: CostWeights(body_acceleration=-1.0), r"^controller\.weights\.body_acceleration must be >= 0 s4/m2, got -1 s4/m2$"),
    (lambda: CostWeights(control_force=0.0), r"^controller\.weights\.control_force must be >= 1e-12 1/N2, got 0 1/N2$"),
    (lambda: NoiseSettings(body_acceleration=0.0), r"^noise\.body_acceleration must be >= 1e-12 m2/s3, got 0 m2/s3$"),
    (lambda: NoiseSettings(preview=-1e-4), r"^noise\.preview must be >= 1e-12 m2/s, got -0\.0001 m2/s$"),
    (lambda: RoadSettings(iso_class="Z"), r"^road\.iso_class must be one of A-H, got 'Z'$"),
    (lambda: RoadSettings(profile="ramp"), r"^road\.profile must be one of random, bump, file, got 'ramp'$"),
    (lambda: RoadSettings(speed=0.0), r"^road\.speed must be >= 0\.1 m/s, got 0 m/s$"),
    (lambda: RoadSettings(profile="file", path="/no/such/profile.csv").make_profile(),
     r"^road\.path must name an existing file, got '/no/such/profile\.csv'$"),
    (lambda: Scenario(plant=PlantSettings(delay=0.033)), r"^plant\.delay must be a whole number of samples"),
    # Bounds before work: nothing absurd reaches the design or the simulator.
    (lambda: QuarterCar(sprung_mass=1e300), r"^vehicle\.sprung_mass must be <= 10000 kg, got 1e\+300 kg$"),
    (lambda: RoadSettings(speed=1e300), r"^road\.speed must be <= 100 m/s, got 1e\+300 m/s$"),
    (lambda: RoadSettings(profile="bump", bump_height=1e300), r"^road\.bump_height must be <= 1 m, got 1e\+300 m$"),
    (lambda: ControllerSettings(delay=100.0), r"^controller\.delay must be <= 10 s, got 100 s$"),
    (lambda: ControllerSettings(sample_time=1e-7), r"^controller\.sample_time must be >= 0\.0001 s, got 1e-07 s$"),
    (lambda: Scenario().replace({"controller.delay": 6.0, "controller.preview": 5.0}),
     r"^controller\.delay \+ controller\.preview = 6\.0 s \+ 5\.0 s \(600 \+ 500 samples of 0\.01 s\) make an "
     r"augmented state of 1105, over the limit of 1000 \(the design would need about 313 MB"),
    (lambda: Scenario().replace({"simulation.duration": 1e9}), r"^simulation\.duration must be <= 1000000 s, got 1000000000 s$"),
    (lambda: Scenario().replace({"controller.sample_time": 1e-4, "controller.delay": 0.0, "controller.preview": 0.0,
                                 "simulation.duration": 1e5}),
     r"^simulation\.duration / controller\.sample_time = 1000000000 samples, over the limit of 100000000$"),
]


@pytest.mark.parametrize("make, message", BAD)
def test_bad_parameter(make, message):
    with pytest.raises(ParameterError, match=message):
        make()


def test_parameter_error_is_a_value_error():
    assert issubclass(ParameterError, ValueError) and issubclass(ScenarioError, ParameterError)


def _write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


BAD_FILES = [
    ("[vehicle]\nsprung_mass = -250.0\n", r"s\.toml: vehicle\.sprung_mass must be >= 10 kg, got -250 kg$"),
    ("[vehicle]\nmass = 250.0\n", r"s\.toml: unknown key vehicle\.mass \(known: sprung_mass, "),
    ("[wheels]\n", r"s\.toml: unknown table \[wheels\]"),
    ("[controller]\ndelay = \"fast\"\n", r"s\.toml: controller\.delay must be a number, got 'fast'$"),
    ("[road]\nseed = 1.5\n", r"s\.toml: road\.seed must be an integer, got 1\.5$"),
    ("[road]\niso_class = \"Q\"\n", r"s\.toml: road\.iso_class must be one of A-H, got 'Q'$"),
    ("[road]\nprofile = \"file\"\npath = \"missing.csv\"\n", r"s\.toml: road\.path must name an existing file"),
    ("[controller]\nweights = { control_force = 0.0 }\n", r"controller\.weights\.control_force must be >= 1e-12 1/N2, got 0 1/N2$"),
    ("[controller]\nweights = { comfort = 1.0 }\n", r"unknown key controller\.weights\.comfort"),
    ("[noise]\nseed = true\n", r"s\.toml: noise\.seed must be an integer, got True$"),
    ("[vehicle\nsprung_mass = 1\n", r"s\.toml: malformed TOML: "),
    ("[plant]\ndelay = 0.015\n", r"s\.toml: plant\.delay must be a whole number of samples"),
    ("[road]\niso_class = \"B\"\nroughness = 1e-4\n", r"s\.toml: road\.roughness and road\.iso_class are both given"),
    ("[controller.weights]\nbody_acceleration = \"x\"\n",
     r"s\.toml: controller\.weights\.body_acceleration must be a number, got 'x'$"),
    ("[simulation]\nduration = 1.005\n", r"s\.toml: simulation\.duration must be a whole number of samples"),
    ("[controller]\nlookahead = false\npreview = 0.1\n",
     r"s\.toml: controller\.preview must be 0 when controller\.lookahead = false \(no look-ahead sensor\), got 0\.1 s$"),
    ("[controller]\nlookahead = \"no\"\n", r"s\.toml: controller\.lookahead must be true or false, got 'no'$"),
]


@pytest.mark.parametrize("text, message", BAD_FILES)
def test_bad_scenario_file(tmp_path, text, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_write(tmp_path, text))


def test_missing_scenario_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"nope\.toml: cannot read the scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_scenario_file_values_and_defaults(tmp_path):
    (tmp_path / "p.csv").write_text("distance,height\n0,0\n100,0.01\n")
    sc = load_scenario(_write(tmp_path, """
[vehicle]
sprung_mass = 300
[road]
profile = "file"
path = "p.csv"
speed = 15.0
roughness = 1e-4
[controller]
delay = 0.1
weights = { body_acceleration = 100.0 }
[plant]
delay = 0.2
[simulation]
duration = 5
"""))
    assert sc.vehicle.sprung_mass == 300.0 and sc.vehicle.unsprung_mass == 30.0
    assert sc.road.roughness_value == 1e-4 and sc.road.path == str(tmp_path / "p.csv")
    assert sc.controller.delay_steps == 10 and sc.controller.preview_steps == 30
    assert sc.controller.weights == CostWeights(body_acceleration=100.0)
    assert sc.true_delay == 0.2 and sc.steps == 500 and sc.name == "s"


def test_binary_garbage_is_one_line(tmp_path):
    path = tmp_path / "garbage.toml"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ScenarioError, match=r"garbage\.toml: a scenario file must be UTF-8 text \(TOML\), byte 128 is not$"):
        load_scenario(path)


def test_deep_nesting_is_one_line(tmp_path):
    path = _write(tmp_path, "x = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ScenarioError, match=r"s\.toml: malformed TOML: arrays or tables nested too deeply$"):
        load_scenario(path)


@pytest.mark.parametrize("text, shortened", [
    (f'[road]\nprofile = "{"x" * 1_000_000}"\n', "(1000002 characters)"),
    (f'[{"y" * 100_000}]\n', "(100000 characters)"),
])
def test_long_values_are_shortened(tmp_path, text, shortened):
    """A megabyte-long value or key is not echoed back: the message stays one short line."""
    with pytest.raises(ScenarioError) as caught:
        load_scenario(_write(tmp_path, text))
    message = str(caught.value)
    assert len(message) < 300 and "\n" not in message and shortened in message


def test_one_error_hierarchy():
    """Every exception the project raises for its own reasons derives from one base, in errors.py."""
    import inspect

    import suspension_preview
    from suspension_preview.common import errors
    from suspension_preview.fmi import build, master, slave
    from suspension_preview.core import road

    ours = [c for c in vars(errors).values() if inspect.isclass(c) and issubclass(c, Exception)]
    assert len(ours) >= 9 and all(issubclass(c, errors.SuspensionPreviewError) for c in ours)
    for module in (suspension_preview, road, build, master, slave):
        defined_here = [c for c in vars(module).values() if inspect.isclass(c) and issubclass(c, Exception)
                        and c.__module__ == module.__name__]
        assert defined_here == [], module.__name__
    assert issubclass(errors.ParameterError, ValueError)


def test_a_bad_step_size_is_a_parameter_error():
    from suspension_preview.fmi.master import Master

    with pytest.raises(ParameterError, match=r"^step_size must be a finite number > 0 \(s\), got -0\.01$"):
        Master({}, -0.01)
