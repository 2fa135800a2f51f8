"""The batched simulator's compiled structured loop (``structured_loop.c``) against its numpy loop and the
reference, its build into the per-user cache and its fallback to numpy.

Tolerance: every signal within 1e-12 of that signal's peak over the batch (the compiled loop sums each
product term by term, numpy in BLAS's order: they differ by rounding, ~1e-15 here).
"""

import numpy as np
import pytest

from suspension_preview import Scenario, design, simulate
from suspension_preview.common import clib
from suspension_preview.fmi import stepper
from suspension_preview.simulation import structured_loop
from suspension_preview.simulation.simulate import SIGNALS, draw

from helpers import dropout_scenario, largest_difference, with_steps, without_lookahead

RTOL = 1e-12

CASES = {
    "l30-Np100": (with_steps(Scenario(), 30, 100), None),
    "l0-Np0": (with_steps(Scenario(), 0, 0), None),
    "nola-l4": (without_lookahead(Scenario(), 4), None),
    "plant-faster": (with_steps(Scenario(), 5, 10), 0.0),
    "bump": (with_steps(Scenario().replace({"road.profile": "bump"}), 3, 20), None),
    "dropouts": (dropout_scenario(), None),  # every pattern of channels
}


def compiled_runs(monkeypatch):
    """A list that records each call of the compiled loop."""
    real, calls = structured_loop.compiled_run, []

    def run(*args):
        calls.append(args[4])
        return real(*args)
    monkeypatch.setattr(structured_loop, "compiled_run", run)
    return calls


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("runs", [1, 37])  # fewer runs than a group of the C loop (16), and two groups and a part
def test_the_compiled_loop_equals_the_numpy_loop_and_the_reference(case, runs, monkeypatch):
    sc, plant_delay = CASES[case]
    lqg = design(sc)
    kwargs = {"steps": 400, "road_seeds": range(runs), "noise_seeds": range(10, 10 + runs),
              "plant_delay": plant_delay}
    calls = compiled_runs(monkeypatch)
    ours = simulate(lqg, **kwargs)
    assert calls == [400]
    numpy_loop, ref = simulate(lqg, method="structured-numpy", **kwargs), simulate(lqg, method="dense", **kwargs)
    assert calls == [400]
    for other in (numpy_loop, ref):
        assert set(ours.signals) == set(SIGNALS)
        error = largest_difference(ours, other)
        assert error <= RTOL, error
        assert all(ours[name].flags.c_contiguous and ours[name].shape == (runs, 400) for name in SIGNALS)
    assert np.abs(ref["control_command"]).max() > 0.0
    for name in ("preview_measurement", "road_rate", "road_height"):
        assert ours[name].tobytes() == ref[name].tobytes(), name


def test_dropouts_happen_in_every_channel_of_the_dropout_case():
    sc, _ = CASES["dropouts"]
    ours = simulate(design(sc), steps=400, road_seeds=range(37), noise_seeds=range(10, 47))
    assert (np.abs(ours["measured_suspension_travel"]) > 0.004).any()
    assert (np.abs(ours["measured_body_acceleration"]) > 0.6).any()
    assert (np.abs(ours["preview_measurement"]) > 0.35).any()


def test_the_loop_is_compiled_once_into_the_cache_with_a_progress_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(clib, "_LOADED", {})
    lqg = design(with_steps(Scenario(), 3, 5))
    first = simulate(lqg, steps=50, road_seeds=range(3))
    folder = tmp_path / "cache" / "suspension-preview" / "structured_loop"
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f"building the compiled simulator loop into {folder} (about 1 s)"
    assert err[1].startswith("built the compiled simulator loop in ") and len(err) == 2
    assert [p.name for p in folder.iterdir()] == [structured_loop.library_path().name]
    monkeypatch.setattr(clib, "_LOADED", {})  # a new process: the cached file is loaded, not compiled
    again = simulate(lqg, steps=50, road_seeds=range(3))
    assert capsys.readouterr().err == ""
    assert all(first[name].tobytes() == again[name].tobytes() for name in SIGNALS)


def test_without_a_compiler_the_simulator_says_so_once_and_steps_in_numpy(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(clib, "COMPILER", "no-such-compiler")
    monkeypatch.setattr(clib, "_LOADED", {})
    calls = compiled_runs(monkeypatch)
    lqg = design(with_steps(Scenario(), 3, 5))
    ours = [simulate(lqg, steps=50, road_seeds=range(3)) for _ in range(2)]
    assert capsys.readouterr().err == ("suspension-preview: the compiled simulator loop is unavailable "
                                       "(no-such-compiler is not on PATH); the simulator steps in numpy\n")
    assert calls == []
    numpy_loop = simulate(lqg, steps=50, road_seeds=range(3), method="structured-numpy")
    assert all(ours[1][name].tobytes() == numpy_loop[name].tobytes() for name in SIGNALS)


def test_draws_for_more_steps_and_a_longer_preview_give_the_same_runs_bit_for_bit():
    """The compiled loop reads the samples of its steps only, from draws made for longer runs."""
    lqg = design(with_steps(Scenario(), 4, 12))
    seeds = {"road_seeds": range(35), "noise_seeds": range(5, 40)}
    draws = draw(lqg.scenario, steps=300, preview_steps=30, **seeds)
    shared, own = simulate(lqg, steps=200, draws=draws, **seeds), simulate(lqg, steps=200, **seeds)
    assert all(shared[name].tobytes() == own[name].tobytes() for name in SIGNALS)
    numpy_loop = simulate(lqg, steps=200, draws=draws, method="structured-numpy", **seeds)
    assert largest_difference(shared, numpy_loop) <= RTOL


def test_each_signal_owns_its_memory():
    """A signal kept alone keeps its own memory alive, not every signal's."""
    lqg = design(with_steps(Scenario(), 3, 5))
    ours = simulate(lqg, steps=300, road_seeds=range(5))
    owners = [ours[name] if ours[name].base is None else ours[name].base for name in SIGNALS]
    assert len({id(owner) for owner in owners}) == len(SIGNALS)
    assert all(owner.nbytes <= ours[name].nbytes + 64 for owner, name in zip(owners, SIGNALS))
