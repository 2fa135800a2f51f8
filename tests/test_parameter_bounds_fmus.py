"""Each rule's boundary values (the bound itself and the nearest value outside it) fed to both FMU
families and to the scenario reader: the three agree on accepting or refusing, with the same
message text, units included (the native FMUs' bounds and texts are generated from the schema)."""

import json
import math
import subprocess
import sys

from suspension_preview.common.errors import ParameterError, ScenarioError
from suspension_preview.core.scenario import PARAMETERS, load_scenario
from suspension_preview.core.schema import Number, Seed, check
from suspension_preview.fmi import native
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.instance import FmuInstance
from suspension_preview.fmi.parameters import fmu_parameters

from fmpy.fmi1 import FMICallException

from helpers import BAD_PARAMETERS_HOST


def _boundary_values(p):
    """The bounds of Parameter ``p`` and the nearest value outside each."""
    rule = p.rule
    if isinstance(rule, Seed):
        return [0, -1, 2**31 - 1]  # 2^31 is no FMI 2.0 Integer: the scenario reader's tests refuse it
    out = []
    if math.isfinite(rule.minimum):
        out += [rule.minimum, math.nextafter(rule.minimum, -math.inf)]
        if rule.strict:
            out.append(math.nextafter(rule.minimum, math.inf))
    if math.isfinite(rule.maximum):
        out += [rule.maximum, math.nextafter(rule.maximum, math.inf)]
    return out


#: Values set with a key so that no rule across keys (the sample grid, the augmented-state limit) has a
#: say: only the key's own rule judges.
_ON_EVERY_GRID = {"controller.delay": 0.0, "controller.preview": 0.0, "plant.delay": 0.0}
_COARSE = {"controller.sample_time": 0.1, **_ON_EVERY_GRID}
CONTEXT = {"controller.sample_time": _ON_EVERY_GRID,
           "controller.delay": _COARSE, "controller.preview": _COARSE, "plant.delay": _COARSE}

#: The values of the findings: a mass of 1e-300 kg (the native plant gave NaN outputs with fmi2OK, the
#: Python one a ZeroDivisionError), a delay of 50 s (a message without its unit).
FINDINGS = [("plant", "vehicle.sprung_mass", 1e-300), ("controller", "vehicle.sprung_mass", 1e-300),
            ("controller", "controller.delay", 50.0)]

CASES = [(fmu, p.key, value) for fmu in ("controller", "plant", "road") for p in fmu_parameters(fmu)
         if isinstance(p.rule, (Number, Seed)) for value in _boundary_values(p)] + FINDINGS


def _values(fmu, key, value):
    """``key = value`` and its context, the keys FMU ``fmu`` has (all of them for fmu None)."""
    own = {p.key for p in fmu_parameters(fmu)} if fmu else set(PARAMETERS)
    return {k: v for k, v in {**CONTEXT.get(key, {}), key: value}.items() if k in own}


def _expected(key, value):
    """None if the schema's rule of ``key`` accepts ``value``, else its message."""
    try:
        check(key, value)
    except ParameterError as exc:
        return str(exc)
    return None


def test_the_cases_cover_every_bound_both_ways():
    verdicts = [_expected(key, value) is None for _, key, value in CASES]
    assert len(CASES) > 100 and any(verdicts) and not all(verdicts)
    assert {key for _, key, _ in CASES} == {p.key for fmu in ("controller", "plant", "road")
                                            for p in fmu_parameters(fmu) if isinstance(p.rule, (Number, Seed))}


def test_the_scenario_reader_agrees_on_every_bound(tmp_path):
    path = tmp_path / "s.toml"
    for key, value in dict.fromkeys((key, value) for _, key, value in CASES):
        path.write_text("".join(f"{k} = {v!r}\n" for k, v in _values(None, key, value).items()))
        try:
            load_scenario(path)
            got = None
        except ScenarioError as exc:
            got = str(exc).removeprefix(f"{path}: ")
        assert got == _expected(key, value), (key, value)


def _native_verdict(path, values):
    inst = FmuInstance(path, "bounds", logging_on=False)
    try:
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set(values)
        try:
            inst.slave.exitInitializationMode()
            return "OK", inst.log_text()
        except FMICallException as exc:
            return exc.status, inst.log_text()
    finally:
        inst.free()


def test_native_fmus_agree_with_the_schema_on_every_bound(native_dir):
    paths = native.native_paths(native_dir)
    for fmu, key, value in CASES:
        expected = _expected(key, value)
        status, log = _native_verdict(paths[fmu], _values(fmu, key, value))
        if expected is None:
            assert status == "OK", (fmu, key, value, log)
        else:
            assert status == 3 and expected in log, (fmu, key, value, expected, log)


def test_python_fmus_agree_with_the_schema_on_every_bound(fmu_dir):
    """In a subprocess, whose exit code shows that the host survived every refusal."""
    paths = fmu_paths(fmu_dir)
    cases = [[str(paths[fmu]), _values(fmu, key, value)] for fmu, key, value in CASES]
    proc = subprocess.run([sys.executable, "-c", BAD_PARAMETERS_HOST, json.dumps(cases)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for (fmu, key, value), (status, _, log) in zip(CASES, json.loads(proc.stdout.strip().splitlines()[-1])):
        expected = _expected(key, value)
        if expected is None:
            assert status == "OK", (fmu, key, value, log)
        else:
            assert status == 4 and expected in log, (fmu, key, value, expected, log)
