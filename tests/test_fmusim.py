"""The FMUs in fmusim, the simulator of the Modelica Reference-FMUs (v0.0.39): a host that shares no code with
the project's master or its C host.

Each native FMU alone: fmusim runs it on the inputs it receives in ``suspension-preview run`` of the default
scenario (paper_bump, native family; read back from result.csv) with the scenario's parameter values, and every
output that result.csv holds equals run's to 1e-12 of that signal's largest magnitude (fmusim writes ``%.16g``;
about 4e-16 is left). fmusim records the outputs after a step before it sets the next inputs, so an output that
an input offsets directly (the plant's body_displacement and wheel_displacement, offset by road_height: its
model description lists that dependency) is, in fmusim's row k, offset by the road_height of row k - 1; the
comparison takes that offset off both. The plant's other outputs that list control_command do not see it within
a step while ``plant.delay`` > 0 (0.05 s here).

The pythonfmu FMUs in fmusim: 20 runs of each (3 outside the stress tier) exit 0 with the same rows and no
heap-corruption abort at exit (``suspension_preview.fmi.exit_guard``); fmusim embeds Python through the FMU, so
it gets libpython and the site-packages as any such host (docs/fmus.md, "Hosts").

fmusim is built once by hand (docs/toolchains.md) and found through ``SP_FMUSIM`` or in
``helpers.TOOL_FOLDERS``; without it these tests skip, under CI too (no package registry has it).
"""

import subprocess

import numpy as np
import pytest
from fmpy import read_model_description

from suspension_preview.commands.run import run_scenario
from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi import native
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.interfaces import INTERFACES
from suspension_preview.fmi.parameters import start_values

from helpers import built_tool, embedding_environment

pytestmark = pytest.mark.external

FMUS = ("road", "controller", "plant")
#: Outputs that an input offsets within the step (output -> that input), as the model descriptions list them.
OFFSET_BY = {"body_displacement": "road_height", "wheel_displacement": "road_height"}
RUNS = 20  # runs of each pythonfmu FMU in the stress tier


@pytest.fixture(scope="session")  # before the session's FMU builds: a missing tool skips at once
def fmusim():
    return built_tool("SP_FMUSIM", "fmusim")


@pytest.fixture(scope="module")
def default_run(native_dir, tmp_path_factory):
    """(scenario, result.csv as a structured array) of the default scenario run with the native FMUs."""
    scenario = paper_bump()
    out = tmp_path_factory.mktemp("run")
    run_scenario(scenario, out, fmu_dir=native_dir, family="native")
    return scenario, np.genfromtxt(out / "result.csv", delimiter=",", names=True)


def _literal(value):
    """A start value as fmusim's --start-value reads it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def _simulate(fmusim, path, fmu, scenario, result, folder, steps=None, env=None):
    """fmusim on the FMU ``path`` (``fmu``: road, controller, plant) with the scenario's parameter values and
    the inputs of ``result``; returns (completed process, the output CSV as a structured array or None)."""
    steps = scenario.steps if steps is None else steps
    h = scenario.controller.sample_time
    out = folder / f"{fmu}_out.csv"
    command = [str(fmusim), "--interface-type", "cs", "--stop-time", repr(steps * h), "--output-interval", repr(h),
               "--output-file", str(out)]
    inputs = [name for name, *_ in INTERFACES[fmu].inputs]
    if inputs:
        table = folder / f"{fmu}_in.csv"
        columns = ["time", *inputs]
        table.write_text(",".join(columns) + "\n" + "".join(
            ",".join(repr(float(row[c])) for c in columns) + "\n" for row in result[:steps + 1]))
        command += ["--input-file", str(table)]
    for name, value in start_values(scenario)[fmu].items():
        command += ["--start-value", name, _literal(value)]
    proc = subprocess.run([*command, str(path)], capture_output=True, text=True, timeout=600, env=env)
    rows = np.genfromtxt(out, delimiter=",", names=True) if out.is_file() else None
    return proc, rows


@pytest.mark.parametrize("fmu", FMUS)
def test_native_fmu_alone_in_fmusim_gives_runs_outputs(fmusim, native_dir, default_run, fmu, tmp_path):
    """The native FMU in fmusim on run's inputs: exit 0, 501 rows at run's times, every output in result.csv
    equal to run's to 1e-12 of its largest magnitude."""
    scenario, result = default_run
    path = native.native_paths(native_dir)[fmu]
    proc, rows = _simulate(fmusim, path, fmu, scenario, result, tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert rows is not None and rows.shape == result.shape, proc.stdout[-2000:]
    np.testing.assert_allclose(rows["time"], result["time"], rtol=0, atol=1e-12)
    dependencies = {o.variable.name: [d.name for d in o.dependencies or []]
                    for o in read_model_description(str(path)).outputs}
    compared = [name for name in dependencies if name in result.dtype.names]
    assert compared, f"no output of {fmu} is a column of result.csv"
    print(f"\n{fmu} in fmusim against run (max |difference| / max |value|):")
    for name in compared:
        mine, theirs = rows[name].copy(), result[name].copy()
        if name in OFFSET_BY:
            source = OFFSET_BY[name]
            assert dependencies[name] == [source]
            theirs -= result[source]
            mine[1:] -= result[source][:-1]  # fmusim's row k holds the offset of row k - 1
            mine[0] -= result[source][0]
        scale = np.max(np.abs(result[name]))
        difference = np.max(np.abs(mine - theirs))
        print(f"  {name}: {difference / scale:.2e}")
        assert scale > 0, name
        assert difference <= 1e-12 * scale, f"{name}: {difference:.3g} > 1e-12 * {scale:.3g}"


@pytest.mark.parametrize("fmu", FMUS)
def test_pythonfmu_fmu_in_fmusim_exits_cleanly(fmusim, fmu_dir, default_run, fmu, tmp_path):
    """The pythonfmu FMU in fmusim, 3 runs of 20 steps (20 in the stress tier)."""
    _exits_cleanly(fmusim, fmu_dir, default_run, fmu, tmp_path, runs=3)


@pytest.mark.stress
@pytest.mark.parametrize("fmu", FMUS)
def test_pythonfmu_fmu_in_fmusim_exits_cleanly_20_times(fmusim, fmu_dir, default_run, fmu, tmp_path):
    """The pythonfmu FMU in fmusim, 20 runs of 20 steps."""
    _exits_cleanly(fmusim, fmu_dir, default_run, fmu, tmp_path, runs=RUNS)


def _exits_cleanly(fmusim, fmu_dir, default_run, fmu, tmp_path, runs):
    """``runs`` runs of 20 steps on run's inputs: each exits 0 (134 is the abort of a corrupted heap at exit)
    with 21 rows, the same in every run."""
    scenario, result = default_run
    path = fmu_paths(fmu_dir)[fmu]
    env = embedding_environment()
    first = None
    for _ in range(runs):
        proc, rows = _simulate(fmusim, path, fmu, scenario, result, tmp_path, steps=20, env=env)
        out = proc.stdout[-2000:] + proc.stderr[-2000:]
        assert proc.returncode == 0, out
        assert "corrupted" not in out, out
        assert rows is not None and rows.shape == (21,), out
        if first is None:
            first = rows
        assert np.array_equal(rows.view(np.float64), first.view(np.float64)), out
