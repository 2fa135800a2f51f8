"""Sweep figures name every axis with its unit and every headline setting the part holds fixed."""

from pathlib import Path

import pytest

from suspension_preview.sweeps.sweep_file import load_sweep, sweep_from_dict
from suspension_preview.sweeps.sweep_plots import figure_title, key_label

SWEEPS = Path(__file__).resolve().parents[1] / "scenarios" / "sweeps"


@pytest.mark.parametrize("key, label", [
    ("controller.delay", "controller.delay (s)"),
    ("road.speed", "road.speed (m/s)"),
    ("vehicle.suspension_damping", "vehicle.suspension_damping (N.s/m)"),
    ("controller.weights.body_acceleration", "controller.weights.body_acceleration (s4/m2)"),
    ("road.iso_class", "road.iso_class"),  # a text: no unit
])
def test_an_axis_label_carries_its_unit(key, label):
    assert key_label(key) == label


def test_the_delay_robustness_titles_state_the_preview_they_hold():
    sweep = load_sweep(SWEEPS / "delay_robustness.toml", allow_large=True)
    titles = {part.name: figure_title(sweep, part).replace("\n", " ") for part in sweep.parts}
    assert titles["with_preview"].startswith("analytic: with_preview | controller.preview = 0.3 s,")
    assert titles["without_preview"].startswith("analytic: without_preview | controller.preview = 0 s,")
    for title in titles.values():
        assert "road.speed = 20 m/s" in title and "road.iso_class = C" in title
        assert "controller.delay =" not in title and "plant.delay =" not in title  # the axes, not held


def test_a_title_names_what_no_axis_varies_and_leaves_out_what_does_not_apply():
    sweep = sweep_from_dict({"base": {"road": {"profile": "bump", "speed": 10.0},
                                      "controller": {"lookahead": False, "preview": 0.0}},
                             "axes": {"controller.delay": [0.0, 0.05]}})
    (part,) = sweep.parts
    title = figure_title(sweep, part).replace("\n", " ")
    assert title == ("analytic | controller.preview = 0 s, controller.lookahead = false, road.speed = 10 m/s, "
                     "road.profile = bump")  # no class for a bump, no plant delay when unset
