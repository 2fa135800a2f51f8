"""Every command that writes a folder leaves one folder that ``check`` accepts: run, reproduce (on either
executor), sweep (analytic and cosim)."""

import pytest

from suspension_preview.commands import cli

SHORT_RUN = "[road]\nprofile = \"bump\"\nspeed = 10.0\nbump_start = 0.1\n[simulation]\nduration = 0.3\n"


def _check(folder, capsys):
    capsys.readouterr()
    code = cli.main(["check", str(folder)])
    out, err = capsys.readouterr()
    return code, out, err


def test_run_leaves_one_checked_result_set(tmp_path, fmu_dir, capsys):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT_RUN)
    out = tmp_path / "run"
    assert cli.main(["run", str(scenario), "--out", str(out), "--fmu-dir", str(fmu_dir)]) == 0
    code, text, err = _check(out, capsys)
    assert (code, err) == (0, "") and "one consistent result set" in text, text


@pytest.mark.parametrize("jobs", [1, 2])
def test_reproduce_leaves_one_checked_result_set(tmp_path, fmu_dir, capsys, jobs):
    from suspension_preview.commands.reproduce import reproduce

    out = tmp_path / "paper"
    tables = reproduce(out, seeds=4, rows={"table1": [0]}, fmu_dir=fmu_dir, jobs=jobs)
    assert tables["complete"] is True
    code, text, err = _check(out, capsys)
    assert (code, err) == (0, "") and "one consistent result set" in text, text


@pytest.mark.parametrize("mode", ["analytic", "cosim"])
def test_sweep_leaves_one_consistent_folder(tmp_path, fmu_dir, capsys, mode):
    path = tmp_path / "s.toml"
    path.write_text(f'mode = "{mode}"\n[base.simulation]\nduration = 0.3\n[axes]\n"plant.delay" = [0.0, 0.05]\n')
    out = tmp_path / "sweep"
    args = ["sweep", str(path), "--out", str(out), "--workers", "1", "--no-plots", "--fmu-dir", str(fmu_dir)]
    assert cli.main(args) == 0
    code, text, err = _check(out, capsys)
    assert (code, err) == (0, "") and text == f"{out}: one consistent sweep of {path}, 2 of 2 cells\n", text
