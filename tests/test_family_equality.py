"""The same seeds give the same run everywhere: `run` with the pythonfmu FMUs and with the native FMUs
write the same result.csv and passive.csv for every shipped scenario, and run i of the batched
simulator equals a co-simulation with the seeds road.seed + i and noise.seed + i.

Tolerance: 1e-9 of each column's peak (the draws are bit for bit the same, noise.py; what remains is
the rounding of the two controllers' and plants' arithmetic, about 1e-12 of the peak).
"""

import json
import tomllib

import numpy as np
import pytest

from suspension_preview.commands.cli import main
from suspension_preview.core.lqg import design
from suspension_preview.core.scenario import load_scenario
from suspension_preview.fmi.system import cosimulate
from suspension_preview.simulation.simulate import batch_seeds, simulate

from helpers import ROOT

TOLERANCE = 1e-9          # of each column's peak
LONGEST = 5.0             # s: longer shipped scenarios run shortened to this (about 10 s for both families)
MOST_STEPS = 1000         # and to at most this many samples (a 1 kHz scenario: 1 s)
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def _toml(table, prefix=""):
    """``table`` (nested dicts of numbers, strings, booleans and lists) as TOML text."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = [f"{k} = {value(v)}" for k, v in table.items() if not isinstance(v, dict)]
    for k, v in table.items():
        if isinstance(v, dict):
            lines += ["", f"[{prefix}{k}]", _toml(v, f"{prefix}{k}.")]
    return "\n".join(lines)


def _shortened(path, folder):
    """A copy of scenario file ``path`` in ``folder`` (same name) that runs at most LONGEST seconds, its
    profile path made absolute."""
    data = tomllib.loads(path.read_text())
    simulation = data.setdefault("simulation", {})
    scenario = load_scenario(path)
    simulation["duration"] = min(scenario.duration, LONGEST, MOST_STEPS * scenario.controller.sample_time)
    road = data.get("road", {})
    if "path" in road:
        road["path"] = str((path.parent / road["path"]).resolve())
    copy = folder / path.name
    copy.write_text(_toml(data) + "\n")
    return copy


def _columns(path):
    return np.genfromtxt(path, delimiter=",", names=True)


def _assert_equal_to_the_peak(a, b, where):
    assert a.dtype.names == b.dtype.names and a.shape == b.shape, where
    for name in a.dtype.names:
        peak = np.max(np.abs(a[name]))
        assert np.max(np.abs(a[name] - b[name])) <= TOLERANCE * peak, (where, name)


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_both_families_write_the_same_results(path, tmp_path, fmu_dir, native_dir):
    """`run S` and `run S --fmus native` (S shortened to LONGEST seconds): the same exit code and
    result.csv and passive.csv equal to 1e-9 of each column's peak."""
    scenario = _shortened(path, tmp_path)
    python, native = tmp_path / "python", tmp_path / "native"
    status = main(["run", str(scenario), "--out", str(python), "--fmu-dir", str(fmu_dir)])
    assert main(["run", str(scenario), "--fmus", "native", "--out", str(native), "--fmu-dir", str(native_dir)]) == status
    for name in ("result.csv", "passive.csv"):
        _assert_equal_to_the_peak(_columns(python / name), _columns(native / name), (path.stem, name))


@pytest.mark.parametrize("name, duration", [("paper_bump", 3.0), ("paper_table1", 3.0), ("measured_profile", 3.0)])
def test_batch_run_i_is_the_cosimulation_with_seeds_plus_i(name, duration, fmu_dir, native_dir):
    """simulate(road_seeds=[road.seed + i]) (the noise seeds by default noise.seed + i) equals, run for
    run, a co-simulation of the scenario with road.seed + i and noise.seed + i, in both families, to
    1e-9 of each signal's peak."""
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml").replace({"simulation.duration": duration})
    road_seeds, noise_seeds = batch_seeds(sc, 3)
    batch = simulate(design(sc), steps=sc.steps + 1, road_seeds=road_seeds)  # rows include t = duration
    for i, family, folder in ((0, "python", fmu_dir), (2, "python", fmu_dir), (2, "native", native_dir)):
        run = cosimulate(sc.replace({"road.seed": road_seeds[i], "noise.seed": noise_seeds[i]}), folder,
                         family=family)
        assert run.complete, run.reason
        for signal in batch.signals:
            peak = np.max(np.abs(batch[signal][i]))
            assert np.max(np.abs(run[signal] - batch[signal][i])) <= TOLERANCE * peak, (name, i, family, signal)
