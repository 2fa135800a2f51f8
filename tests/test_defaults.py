"""One default scenario for every command that takes one, named in its first line; scenarios by name; the
list of them; a sweep file given to a scenario command."""

import json
import re
import shlex
from pathlib import Path

import pytest

from suspension_preview.commands.catalog import BUILT_IN, DEFAULT, shipped
from suspension_preview.commands.cli import main
from suspension_preview.core.lqg import design
from suspension_preview.core.scenario import Scenario, paper_bump

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def test_the_default_is_the_bump_test_for_design_as_for_run(capsys):
    assert DEFAULT == "paper_bump"
    assert main(["design", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scenario"] == {"name": "paper_bump", "source": "built-in"}
    assert out["performance_index"] == pytest.approx(design(paper_bump()).performance_index, rel=1e-12)
    assert out["augmented_state_dimension"] == 4 + 5 + 10 + 1  # lambda = 0.05 s, Tp = 0.1 s
    assert main(["design"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "scenario: paper_bump (built-in)"
    assert lines[1].startswith("design for delay 0.05 s, preview 0.1 s, plant delay 0.05 s")


def test_run_names_its_scenario_in_its_first_line_and_leaves_no_lock(tmp_path, fmu_dir, capsys):
    out = tmp_path / "bump"
    assert main(["run", "--out", str(out), "--fmu-dir", str(fmu_dir)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "scenario: paper_bump (built-in)"
    assert lines[1].startswith("paper_bump: 500 steps of 0.01 s")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bump"]  # no bump.lock beside it


def test_export_names_its_scenario_in_its_first_line(tmp_path, fmu_dir, capsys):
    assert main(["export", "--ssp", str(tmp_path / "loop.ssp"), "--fmu-dir", str(fmu_dir)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "scenario: paper_bump (built-in)"
    assert lines[1].startswith(f"wrote {tmp_path / 'loop.ssp'}: the loop with the parameter set 'paper_bump'")


def test_a_file_is_named_with_its_path(capsys):
    path = SCENARIOS / "paper_table2.toml"
    assert main(["design", str(path)]) == 0
    assert capsys.readouterr().out.splitlines()[0] == f"scenario: paper_table2 ({path})"


def test_a_shipped_scenario_by_name_is_its_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the name works from any folder
    assert main(["design", "paper_table1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scenario"] == {"name": "paper_table1", "source": str(SCENARIOS / "paper_table1.toml")}
    assert out["performance_index"] == pytest.approx(design(Scenario()).performance_index, rel=1e-12)


def test_an_unknown_name_is_one_line_that_points_to_the_list(capsys):
    assert main(["design", "no_such_scenario"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == ("suspension-preview design: error: no_such_scenario: no such scenario file, and no "
                            "scenario of that name (`suspension-preview --list-scenarios` lists them)\n")


@pytest.mark.parametrize("argv", [["--list-scenarios"], ["run", "--list-scenarios"], ["design", "--list-scenarios"],
                                  ["export", "--list-scenarios"]])
def test_list_scenarios_names_each_with_a_line(argv, capsys):
    with pytest.raises(SystemExit) as caught:
        main(argv)
    assert caught.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "built-in (the default of run, design and export when no scenario is given: paper_bump):"
    assert re.fullmatch(r"  paper_bump +Figure 2 of the paper: the bump .* at 10 m/s, Tp = 0\.1 s, lambda = 0\.05 s, 5 s",
                        lines[1])
    assert lines[2] == f"shipped in {SCENARIOS} (give the name or the file):"
    files = sorted(SCENARIOS.glob("*.toml"))
    assert len(files) >= 8
    for path, line in zip(files, lines[3:]):
        first = path.read_text().splitlines()[0]
        assert re.fullmatch(rf"  {path.stem} +{re.escape(first.lstrip('# '))}", line), line
    sweeps = sorted((SCENARIOS / "sweeps").glob("*.toml"))
    assert lines[3 + len(files)] == f"sweeps shipped in {SCENARIOS / 'sweeps'} (suspension-preview sweep FILE):"
    assert [line.split()[0] for line in lines[4 + len(files):]] == [p.stem for p in sweeps]
    assert set(BUILT_IN) <= {name for name, _, _ in shipped()}  # each built-in scenario is shipped as a file too


def test_the_shipped_bump_file_is_the_built_in_default():
    from suspension_preview.commands.catalog import choose

    assert choose(str(SCENARIOS / "paper_bump.toml")).scenario == paper_bump()


@pytest.mark.parametrize("command", [["run"], ["design"], ["export", "--ssp", "loop.ssp"]])
@pytest.mark.parametrize("given", ["file", "name"])
def test_a_sweep_given_as_a_scenario_points_to_the_sweep_command(tmp_path, monkeypatch, capsys, command, given):
    monkeypatch.chdir(tmp_path)
    path = SCENARIOS / "sweeps" / "paper_tables.toml"
    assert main([command[0], str(path) if given == "file" else "paper_tables", *command[1:]]) == 2
    captured = capsys.readouterr()
    shown = str(path) if given == "file" else "paper_tables"
    what = "a sweep file" if given == "file" else "a sweep"
    assert captured.err == (f"suspension-preview {command[0]}: error: {shown} is {what}, not a scenario: run it with "
                            f"`suspension-preview sweep {path}`\n")
    assert captured.out == "" and list(tmp_path.iterdir()) == []


def test_an_inline_sweep_file_of_the_users_is_recognized_too(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text('[base.road]\nspeed = 10.0\n[axes]\n"controller.preview" = [0.0, 0.1]\n')
    assert main(["design", str(path)]) == 2
    assert "is a sweep file, not a scenario: run it with `suspension-preview sweep" in capsys.readouterr().err


def test_the_manuals_design_examples_print_the_figures_they_state(capsys):
    """Each ``suspension-preview design ...  # ... N %`` line of README.md and of the pages in docs/: the body
    acceleration RMS reduction it prints, rounded to whole percent, is the one the line states."""
    text = "\n".join(p.read_text() for p in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))])
    examples = re.findall(r"^suspension-preview design (.+?)\s+#.*?([+-]\d+) %$", text, re.MULTILINE)
    assert len(examples) >= 2
    for args, percent in examples:
        assert main(["design", *shlex.split(args)]) == 0
        text = capsys.readouterr().out
        printed = re.search(r"^body_acceleration \(m/s\^2\) +\S+ +\S+ +([+-][0-9.]+)%$", text, re.MULTILINE)
        assert round(float(printed.group(1))) == int(percent), (args, text)


def test_a_scenario_file_given_to_sweep_points_to_run(capsys):
    path = SCENARIOS / "rough_class_e.toml"
    assert main(["sweep", str(path)]) == 2
    assert capsys.readouterr().err == (f"suspension-preview sweep: error: {path} is a scenario file, not a sweep: run "
                                       f"it with `suspension-preview run {path}`, or name it as a sweep's base\n")
