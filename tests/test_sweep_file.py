"""Sweep files: the cells they name, and bad files refused in one line before any work starts."""

import re

import pytest

from suspension_preview.commands import cli
from suspension_preview.core.scenario import Scenario
from suspension_preview.sweeps import cluster as sweep_cluster
from suspension_preview.sweeps.sweep_file import load_sweep, sweep_from_dict

AXIS = '[axes]\n"controller.preview" = [0.0, 0.1]\n'

#: (file text, what the one-line message must say)
BAD = [
    ('modes = "analytic"\n' + AXIS, r"unknown key modes \(known: mode, base"),
    ('mode = "fast"\n' + AXIS, r"mode must be one of analytic, montecarlo, cosim, margin, paper, got 'fast'"),
    ('[axes]\n"controller.dealy" = [0.0]\n', r"unknown axis controller\.dealy: an axis is a scenario key"),
    ('[axes]\n"controller.delay" = []\n', r"axis controller\.delay is empty"),
    ('[axes]\n"controller.delay" = [0.05, 0.015]\n',
     r"axis controller\.delay, value 0\.015 \(cell 1: .*\): controller\.delay must be a whole number of samples"),
    ('[axes]\n"vehicle.sprung_mass" = [250.0, -1.0]\n',
     r"axis vehicle\.sprung_mass, value -1\.0: vehicle\.sprung_mass must be >= 10 kg, got -1 kg"),
    ('[axes]\n"road.speed" = [10.0, "fast"]\n', r"axis road\.speed, value 'fast': road\.speed must be a number, got 'fast'"),
    ('[axes]\n"road.iso_class" = ["C", "Z"]\n', r"axis road\.iso_class, value 'Z': road\.iso_class must be one of A-H"),
    ('[axes]\n"road.speed" = { start = 30.0, stop = 10.0, step = 5.0 }\n',
     r"axis road\.speed: range stop must be >= start \(30\.0\), got 10\.0"),
    ('[axes]\n"road.speed" = { start = 10.0, stop = 30.0, step = 0.0 }\n', r"axis road\.speed: range step must be > 0"),
    ('[axes]\n"road.speed" = { start = 10.0, stop = 30.0 }\n',
     r"axis road\.speed: a range needs exactly one of step or num"),
    ('[[zip]]\n"controller.delay" = [0.0, 0.1]\n"plant.delay" = [0.1]\n',
     r"zip\[0\]: the axes of a zip group need the same number of values, got controller\.delay: 2, plant\.delay: 1"),
    ('[axes]\n"plant.delay" = [0.1]\n[[zip]]\n"plant.delay" = [0.1, 0.2]\n"controller.delay" = [0.0, 0.1]\n',
     r"axis plant\.delay is given twice"),
    ('[axes]\n"controller.delay" = [5.0]\n"controller.preview" = [6.0]\n',
     r"\(cell 0: controller\.delay = 5\.0, controller\.preview = 6\.0\): .*augmented state of 1105, over the limit"),
    ('[axes]\n"road.speed" = { start = 1.0, stop = 100.0, num = 1001 }\n"vehicle.sprung_mass" = '
     '{ start = 100.0, stop = 400.0, num = 1000 }\n', r"1001000 cells .* is over 1000000; give --yes to run it"),
    ('mode = "montecarlo"\n' + AXIS, r"seeds must be an integer from 1 to 100000 .* got None"),
    ('seeds = 10\n' + AXIS, r"seeds is used only with mode = 'montecarlo'"),
    ('base = "missing.toml"\n' + AXIS, r"base: .*missing\.toml: cannot read the scenario file"),
    ('[base.vehicle]\nmass = 250.0\n' + AXIS, r"base: unknown key vehicle\.mass"),
    ('[base.road]\nroughness = 1e-4\n[axes]\n"road.iso_class" = ["A", "B"]\n',
     r"axis road\.iso_class has no effect: the base sets road\.roughness"),
    ('mode = "analytic"\n', r"no axes: give \[axes\], \[\[zip\]\] or \[\[part\]\]"),
    ('[axes]\n"road.speed" = [10.0, 10.0]\n', r"axis road\.speed: value 10\.0 is given twice"),
    ('[axes\n', r"malformed TOML"),
]


@pytest.mark.parametrize("text, message", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_sweep_file_is_one_line_and_exit_2_before_any_work(tmp_path, capsys, monkeypatch, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started for a bad sweep file")
    monkeypatch.setattr(sweep_cluster, "cluster_client", no_cluster)
    out = tmp_path / "out"
    code = cli.main(["sweep", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"suspension-preview sweep: error: {path}: ")
    assert re.search(message, lines[0]), lines[0]
    assert not out.exists()  # nothing written either


def test_ranges_zip_and_parts_name_the_cells_in_order():
    sweep = sweep_from_dict({
        "axes": {"controller": {"preview": {"start": 0.0, "stop": 0.3, "step": 0.1}}},
        "part": [{"name": "aware", "zip": [{"controller.delay": [0.1, 0.2], "plant.delay": [0.1, 0.2]}]},
                 {"name": "ignoring", "axes": {"plant.delay": {"start": 0.1, "stop": 0.2, "num": 2}}}],
    })
    # 0.1 * 3 is 0.30000000000000004 in floating point: range values are rounded to 12 digits.
    assert sweep.parts[0].axes[0].values == ((0.0,), (0.1,), (0.2,), (0.3,))
    assert sweep.size == 4 * 2 + 4 * 2
    cells = sweep.cells()
    assert [c.index for c in cells] == list(range(16))
    assert cells[1].part == "aware" and cells[1].values == {"controller.preview": 0.0, "controller.delay": 0.2,
                                                            "plant.delay": 0.2}
    assert cells[9].part == "ignoring" and cells[9].values == {"controller.preview": 0.0, "plant.delay": 0.2}
    assert sweep.keys == ("controller.preview", "controller.delay", "plant.delay")
    # A cell's scenario is the base with its values, as Scenario.replace makes it.
    for cell in (cells[1], cells[9], cells[15]):
        assert sweep.scenario(cell) == sweep.base.replace(cell.values)


def test_integer_ranges_stay_integers_and_the_digest_follows_the_cells():
    a = sweep_from_dict({"axes": {"road.seed": {"start": 1, "stop": 7, "step": 3}}})
    assert a.parts[0].axes[0].values == ((1,), (4,), (7,))
    same = sweep_from_dict({"axes": {"road.seed": [1, 4, 7]}})
    other = sweep_from_dict({"axes": {"road.seed": [1, 4, 8]}})
    assert a.digest() == same.digest() != other.digest()


def test_base_file_is_relative_to_the_sweep_file(tmp_path):
    (tmp_path / "base.toml").write_text("[controller]\ndelay = 0.1\npreview = 0.2\n")
    (tmp_path / "s.toml").write_text('base = "base.toml"\n[axes]\n"plant.delay" = [0.0, 0.1]\n')
    sweep = load_sweep(tmp_path / "s.toml")
    assert sweep.base.controller.delay == 0.1 and sweep.base.controller.preview == 0.2
    assert sweep.scenario(sweep.cells()[0]).true_delay == 0.0


def test_default_base_is_the_paper_scenario():
    sweep = sweep_from_dict({"axes": {"road.speed": [10.0]}}, name="s")
    assert sweep.base == Scenario(name="s")
