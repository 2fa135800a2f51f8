"""The run command: result files, scenarios, metrics, faults with partial results."""

import json
import math
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from suspension_preview import analyze, design, load_scenario
from suspension_preview.commands.cli import main
from suspension_preview.common.errors import AlgebraicLoopError
from suspension_preview.core.scenario import flatten, paper_bump
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.master import CosimError, Master
from suspension_preview.fmi.system import cosimulate
from suspension_preview.reports.files import COLUMNS
from suspension_preview.reports.metrics import ride_metrics

from helpers import assert_metrics_agree, signal_in_exchange

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_default_run_writes_everything(tmp_path, fmu_dir, capsys):
    out = tmp_path / "bump"
    assert main(["run", "--out", str(out), "--fmu-dir", str(fmu_dir)]) == 0
    result = read_csv(str(out / "result.csv"))
    passive = read_csv(str(out / "passive.csv"))
    assert set(("time",) + COLUMNS) <= set(result.dtype.names)
    assert result.size == passive.size == 501  # t = 0 .. 5 s, the stop time included
    assert result["time"][-1] == pytest.approx(5.0, abs=1e-12)
    np.testing.assert_allclose(np.diff(result["time"]), 0.01, rtol=1e-9)
    np.testing.assert_array_equal(passive["control_force"], 0.0)
    np.testing.assert_array_equal(result["road_height"], passive["road_height"])  # same road
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is True and summary["scenario"] == "paper_bump"
    for run in ("controlled", "passive"):
        assert set(summary[run]["peak"]) == set(summary[run]["rms"]) == {
            "body_acceleration", "suspension_travel", "tire_deflection", "control_force"}
    assert summary["controlled"]["peak"]["body_acceleration"] == pytest.approx(
        np.abs(result["body_acceleration"]).max(), rel=1e-12)
    assert summary["reduction_percent"]["peak"]["body_acceleration"] > 20.0
    assert summary["analytic_rms"]["controlled"]["body_acceleration"] == pytest.approx(
        analyze(design(paper_bump())).rms["body_acceleration"], rel=1e-12)
    for png in ("time_histories.png", "acceleration_psd.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "paper_bump" in printed and "reduction = 1 - controlled / passive (+ is better" in printed
    # The passive car leaves the 8 cm rattle space on the bump (8.7 cm, for any noise seed); each run is
    # flagged and warned about exactly when its travel peak leaves it (the controlled one's depends on the seed).
    assert summary["passive"]["rattle"]["exceeded"]
    for run in ("controlled", "passive"):
        exceeded = summary[run]["peak"]["suspension_travel"] > 0.08
        assert summary[run]["rattle"]["exceeded"] is exceeded
        assert (f"warning: {run}: suspension travel exceeds the rattle space of +-0.08 m" in printed) is exceeded


def test_streamed_summary_equals_the_batch_metrics_of_the_written_rows(tmp_path, fmu_dir):
    """summary.json, computed while the rows streamed to disk, against ride_metrics of the CSV rows read
    back (exact: repr floats): numbers within 1e-12 relative (sums by chunk against sums at once), flags equal."""
    from suspension_preview.commands.run import run_scenario

    sc = load_scenario(SCENARIOS / "rough_class_e.toml").replace({"simulation.duration": 12.0})
    run_scenario(sc, tmp_path, fmu_dir)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for label, csv in (("controlled", "result.csv"), ("passive", "passive.csv")):
        rows = read_csv(str(tmp_path / csv))
        assert rows.size == sc.steps + 1
        assert_metrics_agree(summary[label], ride_metrics({n: rows[n] for n in rows.dtype.names}, sc), 1e-12,
                             f"{label}.")


def test_plots_of_a_run_that_fails_at_step_0_are_marked_incomplete(monkeypatch, tmp_path, fmu_dir):
    """The FMUs refuse their parameters: no rows. The plots are drawn with complete=False and a title that
    says INCOMPLETE and how far each run got."""
    import suspension_preview.fmi.system as system
    import suspension_preview.reports.plots as plots
    from suspension_preview.commands.run import run_scenario

    real = system.start_values

    def bad(scenario):
        params = real(scenario)
        params["plant"]["vehicle.sprung_mass"] = -1.0
        return params

    drawn = {}
    for name in ("time_histories", "acceleration_psd"):
        def spy(path, *args, _name=name, _real=getattr(plots, name), **kwargs):
            drawn[_name] = (args[-1], kwargs)
            return _real(path, *args, **kwargs)
        monkeypatch.setattr(plots, name, spy)
    monkeypatch.setattr(system, "start_values", bad)
    run_scenario(paper_bump(), tmp_path, fmu_dir)
    for name, (title, kwargs) in drawn.items():
        assert kwargs["complete"] is False, name
        assert "INCOMPLETE: controlled no rows, passive no rows of 5 s" in title, name
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


def _loaded(scenario, table, key):
    """The value a scenario holds for ``[table] key`` of its file (a nested table as a dict)."""
    keys = flatten(scenario)
    prefix = f"{table}.{key}"
    if prefix in keys:
        return keys[prefix]
    return {k[len(prefix) + 1:]: v for k, v in keys.items() if k.startswith(prefix + ".")}


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_scenarios_load_and_say_what_they_show(path):
    """The first line is a sentence saying what the scenario shows; loaded, it holds every value the file sets."""
    text = path.read_text()
    first = text.splitlines()[0]
    assert first.startswith("# ") and first.endswith(".") and len(first.split()) >= 6
    sc = load_scenario(path)
    assert sc.name == path.stem
    data = tomllib.loads(text)
    assert data  # a shipped scenario sets something
    for table, values in data.items():
        for key, value in values.items():
            if (table, key) == ("road", "path"):  # relative to the scenario file
                value = str(path.parent / value)
            held = _loaded(sc, table, key)
            if isinstance(value, dict):  # controller.weights: only the keys the file sets
                held = {k: held[k] for k in value}
            assert held == value, f"{table}.{key}: file {value!r}, loaded {held!r}"


def test_paper_bump_file_is_the_builtin_default():
    assert load_scenario(SCENARIOS / "paper_bump.toml") == paper_bump()


def test_long_random_run_matches_the_analytic_rms(fmu_dir):
    """120 s co-simulated: mean square within 4 standard errors of 24 batch means (~99.99 %)
    plus 1 % for the start from rest."""
    sc = load_scenario(SCENARIOS / "long_run.toml").replace({"simulation.duration": 120.0})
    result = cosimulate(sc, fmu_dir)
    expected = analyze(design(sc)).rms
    for name in ("body_acceleration", "suspension_travel", "tire_deflection", "control_force"):
        x = result[name][200:] ** 2
        batches = x[: x.size - x.size % 24].reshape(24, -1).mean(axis=1)
        se = batches.std(ddof=1) / math.sqrt(batches.size)
        assert abs(batches.mean() - expected[name] ** 2) <= 4 * se + 0.01 * expected[name] ** 2, name


def _short_profile_scenario(tmp_path):
    (tmp_path / "short.csv").write_text("distance,height\n0,0\n20,0.02\n40,0\n")  # 40 m: 2 s at 20 m/s
    path = tmp_path / "short.toml"
    path.write_text("# ends early\n[road]\nprofile = \"file\"\npath = \"short.csv\"\n[simulation]\nduration = 5.0\n")
    return path


def test_profile_that_ends_early_keeps_partial_results(tmp_path, fmu_dir):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "suspension_preview.commands.cli", "run", str(_short_profile_scenario(tmp_path)),
                           "--out", str(out), "--fmu-dir", str(fmu_dir)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "ends at 40.0 m" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and "ends at 40.0 m" in summary["reason"]
    rows = read_csv(str(out / "result.csv"))
    # 2 s of road, 0.3 s look-ahead: the reading at k needs w1(k + 30) < 200 samples.
    assert rows.size == 170 == summary["controlled"]["samples"]


def test_failed_run_says_it_replaced_earlier_results(tmp_path, fmu_dir, capsys):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--fmu-dir", str(fmu_dir)]) == 0
    capsys.readouterr()
    assert main(["run", str(_short_profile_scenario(tmp_path)), "--out", str(out), "--fmu-dir", str(fmu_dir)]) == 1
    err = capsys.readouterr().err
    assert "replacing the earlier results" in err and "complete: false" in err


def test_parameter_only_the_fmu_rejects(monkeypatch, tmp_path, fmu_dir):
    """An FMU that refuses its parameters at initialization: no rows, complete false, the FMU's reason."""
    import suspension_preview.fmi.system as system

    real = system.start_values

    def bad(scenario):
        params = real(scenario)
        params["plant"]["vehicle.sprung_mass"] = -1.0
        return params

    monkeypatch.setattr(system, "start_values", bad)
    from suspension_preview.commands.run import run_scenario

    report = run_scenario(paper_bump(), tmp_path / "out", fmu_dir)
    assert not report.complete
    assert "vehicle.sprung_mass must be >= 10 kg, got -1 kg" in report.summary["reason"]
    assert report.summary["controlled"]["samples"] == 0


def test_cosim_error_says_which_fmu_failed_where(fmu_dir):
    """A step the FMUs refuse (0.02 s against their 0.01 s): the first one stepped, at t = 0, with its log."""
    paths = fmu_paths(fmu_dir)
    with Master({n: paths[n] for n in ("road", "plant")}, 0.02) as master:
        with pytest.raises(CosimError) as caught:
            master.run(10)
    exc = caught.value
    assert (exc.instance, exc.phase, exc.time, exc.interrupted) == ("road", "doStep", 0.0, False)
    assert exc.log and {instance for instance, _, _ in exc.log} == {"road"}
    assert any("communication step must equal sample_time=0.01 s, got 0.02 s" in m for _, _, m in exc.log)
    assert str(exc).startswith("road: doStep at t=0.0 s: ") and exc.result.time.size == 1


def test_cosim_error_of_an_exchange_carries_every_fmus_log(monkeypatch, fmu_dir):
    """The plant refuses its mass when first read: no single instance, the plant's reason in the log."""
    import suspension_preview.fmi.system as system

    real = system.start_values

    def bad(scenario):
        params = real(scenario)
        params["plant"]["vehicle.sprung_mass"] = -1.0
        return params

    monkeypatch.setattr(system, "start_values", bad)
    with pytest.raises(CosimError) as caught:
        cosimulate(paper_bump(), fmu_dir)
    exc = caught.value
    assert (exc.instance, exc.phase, exc.time, exc.interrupted) == (None, "initial exchange", None, False)
    assert ("plant", "Error", "get Real: plant plant: vehicle.sprung_mass must be >= 10 kg, got -1 kg") in exc.log
    assert exc.result.time.size == 0


def test_scenario_error_exits_2_naming_file_and_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[vehicle]\nsprung_mas = 250\n")
    proc = subprocess.run([sys.executable, "-m", "suspension_preview.commands.cli", "run", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "bad.toml: unknown key vehicle.sprung_mas" in proc.stderr and "Traceback" not in proc.stderr


def test_algebraic_loop_is_named(fmu_dir):
    paths = fmu_paths(fmu_dir)
    loop = [(("plant", "body_acceleration"), ("plant", "control_command"))]
    with pytest.raises(AlgebraicLoopError, match=r"plant\.body_acceleration -> plant\.body_acceleration"):
        Master({"plant": paths["plant"]}, 0.01, connections=loop)


def test_metrics_tire_lift_off_and_rattle_space():
    sc = paper_bump().replace({"vehicle.rattle_space": 0.05})
    static = sc.vehicle.static_tire_load
    lift = 1.5 * static / sc.vehicle.tire_stiffness
    values = {"body_acceleration": np.zeros(4), "control_force": np.zeros(4),
              "suspension_travel": np.array([0.0, 0.06, -0.02, 0.0]),
              "tire_deflection": np.array([0.0, lift, -lift, 0.0])}
    m = ride_metrics(values, sc)
    assert m["tire_load"]["lifts_off"] is True
    assert m["tire_load"]["peak_fraction"] == pytest.approx(1.5, rel=1e-12)
    assert m["rattle"]["exceeded"] is True and m["rattle"]["peak_fraction"] == pytest.approx(1.2, rel=1e-12)
    assert m["rattle"]["three_sigma"] == pytest.approx(3 * np.std(values["suspension_travel"]), rel=1e-12)


def test_interrupted_run_keeps_its_rows(monkeypatch, tmp_path, fmu_dir, capsys):
    """SIGINT inside step 50's exchange: deferred to the next step boundary, so 51 rows of the controlled run are
    written, marked incomplete, the passive run is not started, exit 130, and the folder is one sealed set."""
    from suspension_preview.reports.result_set import check

    signal_in_exchange(monkeypatch, signal.SIGINT, 50)
    before = signal.getsignal(signal.SIGINT)
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--fmu-dir", str(fmu_dir)]) == 130
    assert signal.getsignal(signal.SIGINT) is before  # the previous handler is back
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and "interrupted by the user" in summary["reason"]
    assert read_csv(str(out / "result.csv")).size == 51 == summary["controlled"]["samples"]
    assert not (out / "passive.csv").exists() and "passive" not in summary
    assert check(out) == []
    assert "incomplete" in capsys.readouterr().err


def test_interruption_is_an_attribute_of_the_error(monkeypatch, fmu_dir):
    """SIGTERM inside step 50's exchange: interrupted with signum SIGTERM, after the plant's step at t = 0.5 s."""
    signal_in_exchange(monkeypatch, signal.SIGTERM, 50)
    with pytest.raises(CosimError) as caught:
        cosimulate(paper_bump(), fmu_dir)
    exc = caught.value
    assert exc.interrupted is True and exc.signum == signal.SIGTERM and (exc.instance, exc.phase) == ("plant", "doStep")
    assert exc.time == pytest.approx(0.5, abs=1e-12) and exc.result.time.size == 51
    assert "interrupted by SIGTERM" in str(exc)
