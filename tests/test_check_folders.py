"""``check DIR`` on every folder a command writes (a run's, a reproduction's, a sweep's) and on what is not one:
an OK line (exit 0) or one line per problem (exit 1), never a traceback."""

import json
import logging
import os
import shutil

import pytest

from suspension_preview.commands.cli import main
from suspension_preview.reports.result_set import staged
from suspension_preview.sweeps.sweep import run_sweep
from suspension_preview.sweeps.sweep_file import sweep_from_dict

SWEEP = {"mode": "analytic", "base": {"controller": {"preview": 0.1}},
         "axes": {"controller.preview": [0.0, 0.1, 0.2], "plant.delay": [0.05, 0.1]}}


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    """A complete analytic sweep of 6 cells (a heat map and curves among its files), computed in this process."""
    from distributed import Client

    out = tmp_path_factory.mktemp("sweeps") / "tiny"
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0",
                silence_logs=logging.ERROR) as client:
        report = run_sweep(sweep_from_dict(SWEEP, source="tiny.toml"), out, client=client)
    assert report.complete and sorted(report.summary["plots"]) == ["curves.png", "heatmap.png"]
    return out


def _check(folder, capsys):
    code = main(["check", str(folder)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_a_complete_sweep_is_one_ok_line(sweep_dir, capsys):
    assert _check(sweep_dir, capsys) == (0, f"{sweep_dir}: one consistent sweep of tiny.toml, 6 of 6 cells\n", "")


def _stored(folder):
    return sorted((folder / "cells").glob("*.json"))


def _edit_json(path, **changes):
    path.write_text(json.dumps({**json.loads(path.read_text()), **changes}))


def _other_digest(d):
    _edit_json(_stored(d)[1], digest="0" * 64)


def _truncated_csv(d):
    lines = (d / "results.csv").read_text().splitlines(keepends=True)
    (d / "results.csv").write_text("".join(lines[:3]))


def _killed(d):
    _edit_json(d / "sweep.json", running=True)


#: (name, what is done to a copy of the complete sweep, the lines check prints, after "DIR: ")
DAMAGE = [
    ("a stray file", lambda d: (d / "notes.txt").write_text("mine"), ["notes.txt is not a file a sweep writes"]),
    ("a partial cell file", lambda d: (d / "cells" / "000000009.tmp").write_text("{"),
     ["cells/000000009.tmp is a partial file left by a sweep stopped while storing cells (the next sweep into this "
      "folder replaces it)"]),
    ("cells of another sweep", _other_digest,
     ["cells/{second} holds cells of another sweep (its digest is not that of sweep.json)",
      "cells/ holds {rest} cells, sweep.json says 6 are done",
      "results.parquet holds 6 rows, not one for each of the {rest} cells stored in cells/ in order",
      "results.csv holds 6 rows, not one for each of the {rest} cells stored in cells/ in order"]),
    ("a cell file that is not JSON", lambda d: _stored(d)[0].write_text("{"),
     ["cells/{first} cannot be read as stored cells (Expecting property name enclosed in double quotes: line 1 "
      "column 2 (char 1))",
      "cells/ holds {rest0} cells, sweep.json says 6 are done",
      "results.parquet holds 6 rows, not one for each of the {rest0} cells stored in cells/ in order",
      "results.csv holds 6 rows, not one for each of the {rest0} cells stored in cells/ in order"]),
    ("a truncated results.csv", _truncated_csv,
     ["results.csv holds 2 rows, not one for each of the 6 cells stored in cells/ in order"]),
    ("no results.parquet", lambda d: (d / "results.parquet").unlink(), ["results.parquet is missing"]),
    ("a damaged results.parquet", lambda d: (d / "results.parquet").write_bytes(b"PAR1"),
     ["results.parquet cannot be read (Could not open Parquet input source '{parquet}': Parquet file size is 4 bytes, "
      "smaller than the minimum file footer (8 bytes))"]),
    ("a plot missing", lambda d: (d / "heatmap.png").unlink(), ["heatmap.png is listed in sweep.json but missing"]),
    ("a sweep killed while running", _killed,
     ["sweep.json says a sweep is under way, but none is: it was stopped before it finished (killed?); the same "
      "sweep command resumes it"]),
    ("sweep.json not JSON", lambda d: (d / "sweep.json").write_text("{"),
     ["sweep.json cannot be read as JSON (Expecting property name enclosed in double quotes: line 1 column 2 "
      "(char 1))"]),
    ("sweep.json of something else", lambda d: (d / "sweep.json").write_text("[]"),
     ["sweep.json is not a sweep's summary (it needs digest, cells, done, complete, running)"]),
]


@pytest.mark.parametrize("damage, expected", [c[1:] for c in DAMAGE], ids=[c[0] for c in DAMAGE])
def test_each_problem_of_a_sweep_folder_is_one_line(sweep_dir, tmp_path, capsys, damage, expected):
    folder = tmp_path / "copy"
    shutil.copytree(sweep_dir, folder)
    stored = _stored(folder)
    counts = [len(json.loads(p.read_text())["cells"]) for p in stored]
    damage(folder)
    names = {"first": stored[0].name, "second": stored[1].name, "rest": 6 - counts[1], "rest0": 6 - counts[0],
             "parquet": folder / "results.parquet"}
    code, out, err = _check(folder, capsys)
    expected = [line.format(**names) for line in expected]
    assert (code, out) == (1, "")
    assert err.splitlines() == [f"{folder}: {line}" for line in expected]


def test_a_sweep_under_way_is_said_so(sweep_dir, tmp_path, capsys):
    folder = tmp_path / "copy"
    shutil.copytree(sweep_dir, folder)
    _killed(folder)
    (tmp_path / "copy.lock").write_text(f"{os.getpid()}\n")  # a live writer holds the folder's lock
    assert _check(folder, capsys) == (1, "", f"{folder}: a sweep is writing into it now (process {os.getpid()}); "
                                             f"check it when that sweep has ended\n")


def test_a_reproduction_folder_is_one_ok_line(tmp_path, capsys):
    out = tmp_path / "paper"
    with staged(out, ("tables.json", "report.md", "manifest.json")) as stage:
        (stage.path / "tables.json").write_text("{}")
        (stage.path / "report.md").write_text("# report\n")
        sealed = stage.seal("manifest.json")
    assert _check(out, capsys) == (0, f"{out}: one consistent result set, run {sealed['run_id']}\n", "")


@pytest.mark.parametrize("setup, expected", [
    (lambda f: None, "no such folder"),
    (lambda f: f.write_text("x"), "a file, not a folder of results"),
    (lambda f: f.mkdir(), "no results here: no summary.json (run), manifest.json (reproduce) or sweep.json (sweep)"),
], ids=["missing", "a file", "empty"])
def test_what_holds_no_results_is_one_line(tmp_path, capsys, setup, expected):
    folder = tmp_path / "f"
    setup(folder)
    assert _check(folder, capsys) == (1, "", f"{folder}: {expected}\n")


@pytest.mark.parametrize("manifest, expected", [
    ('{"run_id": "r", "files": ["a.csv"]}', 'no run id and checksums (no "files": a SHA-256 by file name)'),
    ('{"run_id": 3, "files": {}}', 'no run id and checksums (no "run_id")'),
    ("[1", "no run id and checksums (it cannot be read as JSON: Expecting ',' delimiter: line 1 column 3 (char 2))"),
], ids=["files a list", "run id a number", "not JSON"])
def test_a_malformed_manifest_is_one_line(tmp_path, capsys, manifest, expected):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "summary.json").write_text(manifest)
    assert _check(folder, capsys) == (1, "", f"{folder}: {folder / 'summary.json'}: {expected}\n")


def test_a_sealed_sub_folder_whose_manifest_is_not_json_is_one_line(tmp_path, capsys):
    out = tmp_path / "paper"
    with staged(out, ("figure2", "manifest.json")) as stage:
        (stage.path / "figure2").mkdir()
        (stage.path / "figure2" / "manifest.json").write_text("not JSON")
        sealed = stage.seal("manifest.json")
    assert _check(out, capsys) == (1, "", f"{out}: figure2/manifest.json names run None, the set is run "
                                          f"{sealed['run_id']}\n")
