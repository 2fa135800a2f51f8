"""The native controller's structured design and ring-buffer step against the dense C design and step
and against the Python design (``lqg.design_lqg``).

Tolerances, relative to each quantity's largest element: ``Kc``, ``Ke``, the step matrix ``W`` of
``controller.one_matrix_step`` and the predictor gain of every subset of channels 1e-9, ``Pc`` and
``Pe`` 1e-9, J of eq. 51 1e-10 (measured: below 2e-12 against Python, whose 4 x 4 DAREs scipy solves
by a generalized Schur form, and below 2e-13 against the dense C design). The structured step against
the dense step of the same design: commands and estimates 1e-12 over 10,000 steps with dropouts
(measured ~2e-15: summation order only).
"""

import importlib.util
import itertools

import numpy as np
import pytest

from suspension_preview.core.controller import one_matrix_step
from suspension_preview.core.lqg import design_lqg
from suspension_preview.core.scenario import load_scenario

from helpers import ROOT, DESIGN_GRID, DESIGN_IDS, relative, grid_scenario

_spec = importlib.util.spec_from_file_location("native_core", ROOT / "native" / "shim" / "native_core.py")
native_core = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(native_core)

GAIN_RTOL = 1e-9
J_RTOL = 1e-10
STEP_RTOL = 1e-12
STEPS = 10_000


@pytest.fixture(scope="module")
def core(tmp_path_factory):
    """The native core and shim compiled with gcc -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror."""
    return native_core.NativeCore(native_core.build(tmp_path_factory.mktemp("native")))


def native_design(core, scenario, **methods):
    parameters, l, Np = native_core.design_parameters(scenario)
    return core.design(parameters, l, Np, int(scenario.controller.lookahead), **methods)


def masks(m):
    """Every non-empty subset of m channels: (bit mask, bool mask)."""
    out = []
    for bits in itertools.product((False, True), repeat=m):
        if any(bits):
            out.append((sum(1 << c for c, b in enumerate(bits) if b), np.array(bits)))
    return out


def partial_gain(d, mask, m):
    """The C controller's gain of the channel subset ``mask``; Ke when every channel arrived."""
    return d.get("Ke") if mask == (1 << m) - 1 else d.partial_gain(mask)


@pytest.mark.parametrize("l, Np, lookahead, variant", DESIGN_GRID, ids=DESIGN_IDS)
def test_structured_equals_dense_and_python(core, l, Np, lookahead, variant):
    sc = grid_scenario(l, Np, lookahead, variant)
    ours, dense = native_design(core, sc), native_design(core, sc, method="dense")
    ref = design_lqg(sc)
    try:
        assert (ours.method, ours.step_method, dense.method, ref.method) == ("structured",) * 2 + ("dense",
                                                                                                   "structured")
        for name in ("Kc", "Ke", "Pc", "Pe", "W"):
            error = relative(ours.get(name), dense.get(name))
            assert error <= GAIN_RTOL, f"{name} against the dense C design: {error:.2e}"
        for name in ("Kc", "Ke", "Pc", "Pe"):
            error = relative(ours.get(name), getattr(ref, name))
            assert error <= GAIN_RTOL, f"{name} against Python: {error:.2e}"
        assert abs(ours.performance_index / dense.performance_index - 1.0) <= J_RTOL
        assert abs(ours.performance_index / ref.performance_index - 1.0) <= J_RTOL
        s, m = ref.system, ours.m
        for mask, channels in masks(m):
            gain = partial_gain(ours, mask, m)
            assert relative(gain, partial_gain(dense, mask, m)) <= GAIN_RTOL, mask
            assert relative(gain, ref.predictor_gain(channels)) <= GAIN_RTOL, mask
        W = one_matrix_step(s, ref.Kc, ref.Ke, np.ones(m, dtype=bool))
        assert relative(ours.get("W"), W) <= GAIN_RTOL
    finally:
        assert ours.close() == 0 and dense.close() == 0, "a design leaked allocations"


@pytest.mark.parametrize("l, Np, lookahead", [(0, 0, True), (3, 0, True), (0, 4, True), (5, 30, True),
                                              (2, 0, False)])
def test_structured_gains_have_the_car_rows_and_one_road_row(core, l, Np, lookahead):
    """What the ring-buffer step relies on: every subset's gain is exactly 0 outside the car's rows
    0..3 and the row of w1(k+Np-1) (none when Np = 0), which the look-ahead reading updates."""
    sc = grid_scenario(l, Np, lookahead, "paper")
    ours, dense = native_design(core, sc), native_design(core, sc, method="dense")
    try:
        n, m = ours.n, ours.m
        rows = [r for r in range(4, n) if not (Np >= 1 and r == n - 2)]
        for mask, _ in masks(m):
            gain = partial_gain(ours, mask, m)
            assert not gain[rows].any(), mask
            assert gain[:4].any() == bool(mask & 3 or Np == 0), mask  # a car sensor, or w1(k) read itself
            if Np >= 1 and mask & 4:
                assert gain[n - 2].any(), mask
        assert dense.step_method == "dense"
    finally:
        ours.close()
        dense.close()


def _measurements(seed, steps, m):
    """Seeded readings of the size of real ones (m, m/s^2, m/s); 15 % of the steps lose a random
    non-empty subset of channels, so every subset occurs."""
    rng = np.random.default_rng(seed)
    y = rng.standard_normal((steps, m)) * np.array([0.01, 1.0, 0.1])[:m]
    lost = np.flatnonzero(rng.random(steps) < 0.15)
    subsets = rng.integers(1, 1 << m, size=steps)
    for k in lost:
        y[k, [c for c in range(m) if subsets[k] & (1 << c)]] = np.nan
    return y


@pytest.mark.parametrize("l, Np, lookahead", [(0, 0, True), (1, 0, True), (0, 1, True), (5, 30, True),
                                              (30, 100, True), (4, 0, False), (0, 0, False)])
def test_ring_step_equals_the_dense_step(core, l, Np, lookahead):
    """10,000 steps of the same structured design, stepped through the rings and by W (dropouts by
    the dense predict step): the same commands and estimates to 1e-12, the same dropout masks and
    counts, the ring step allocates nothing, and a reset starts the rings over."""
    sc = grid_scenario(l, Np, lookahead, "other")
    rings, dense = native_design(core, sc), native_design(core, sc, step="dense")
    try:
        assert (rings.step_method, dense.step_method) == ("structured", "dense")
        assert dense.method == "structured"
        y = _measurements(17 + l + Np, STEPS, rings.m)
        allocations = rings.allocations
        commands, reference, dropped = np.empty(STEPS), np.empty(STEPS), set()
        for k in range(STEPS):
            commands[k], mask = rings.step(y[k])
            reference[k], dense_mask = dense.step(y[k])
            assert mask == dense_mask
            dropped.add(mask)
        assert rings.allocations == allocations, "a ring step allocated"
        assert len(dropped) == 1 << rings.m  # every subset lost, and none
        assert rings.dropouts == dense.dropouts
        assert relative(commands, reference) <= STEP_RTOL
        assert relative(rings.estimate, dense.estimate) <= STEP_RTOL
        rings.reset()
        dense.reset()
        assert not rings.estimate.any() and rings.dropouts == [0, 0, 0]
        again = [rings.step(y[k])[0] for k in range(100)]
        assert relative(again, [dense.step(y[k])[0] for k in range(100)]) <= STEP_RTOL
        assert relative(again, commands[:100]) <= STEP_RTOL  # from xh(0) = 0 as the first time
    finally:
        assert rings.close() == 0 and dense.close() == 0


def test_hil_scenario_designs_through_the_structure(core):
    """scenarios/hil_1khz.toml (1 kHz, delay 0.05 s, preview 0.5 s): n = 555, the C design takes the
    structured path and steps through the rings, and agrees with Python's (gains 1e-9, J 1e-10)."""
    sc = load_scenario(ROOT / "scenarios" / "hil_1khz.toml")
    assert (sc.controller.sample_time, sc.controller.delay_steps, sc.controller.preview_steps) == (0.001, 50, 500)
    ref = design_lqg(sc)
    ours = native_design(core, sc)
    try:
        assert ours.n == ref.system.dimension == 555
        assert (ours.method, ours.step_method) == ("structured", "structured")
        for name in ("Kc", "Ke"):
            assert relative(ours.get(name), getattr(ref, name)) <= GAIN_RTOL, name
        assert abs(ours.performance_index / ref.performance_index - 1.0) <= J_RTOL
    finally:
        ours.close()
