"""The same three FMUs under an independent master, DNV's libcosim, connected by names.

libcosim is a Jacobi master: all FMUs step from t_k with the inputs set from the outputs the others
showed at t_k, after an initial exchange in initialization mode. Under the timing contract that is
exactly right when no output depends on an input at the same instant, i.e. when the plant's delay
is at least one sample. With l = 0 the plant's body acceleration at t_k contains the command u(k)
given at t_k; a Jacobi master only has u(k-1) in the plant's input when it reads the plant, so its
trajectories differ from the contract's (a sequential master such as ours reads the controller
first). Hence l >= 1 here.
"""

import numpy as np
import pytest

from suspension_preview import design, simulate
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.parameters import start_values

from helpers import LIBCOSIM_SIGNALS, run_libcosim, with_steps

pytestmark = pytest.mark.external
libcosim = pytest.importorskip("libcosimpy.CosimExecution")

@pytest.mark.parametrize("l, Np, lookahead", [(5, 30, True), (30, 10, True), (5, 0, False)])
def test_libcosim_equals_the_core(paper, fmu_dir, l, Np, lookahead):
    sc = with_steps(paper, l, Np).replace({"simulation.duration": 2.0, "controller.lookahead": lookahead})
    params = start_values(sc)
    params["road"].pop("road.path")  # an empty string: the start value already
    out = run_libcosim(fmu_paths(fmu_dir), params, sc.steps)
    ref = simulate(design(sc), steps=sc.steps + 1)
    for signal in LIBCOSIM_SIGNALS:
        steps, values = out[signal]
        assert steps.size >= sc.steps - 1
        expected = ref[signal][0][steps]  # sample of step s is the value at t_s
        scale = np.abs(ref[signal][0]).max()
        # The same 1e-12 as the other FMU-against-core tests: libcosim only carries the FMUs'
        # doubles from output to input and into its observer, unchanged. Its runs here equal our
        # own master's bit for bit, and both differ from the core by ~1e-15 of the scale (the
        # controller FMU's dense step against the simulator's structured one).
        np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12 * scale, err_msg=signal)


def test_libcosim_differs_at_zero_delay_as_a_jacobi_master_must(paper, fmu_dir):
    """With l = 0 the Jacobi master feeds the plant u(k-1) where the contract has u(k)."""
    sc = with_steps(paper, 0, 10).replace({"simulation.duration": 1.0})
    params = start_values(sc)
    params["road"].pop("road.path")
    steps, values = run_libcosim(fmu_paths(fmu_dir), params, sc.steps)["body_acceleration"]
    ref = simulate(design(sc), steps=sc.steps + 1)["body_acceleration"][0][steps]
    assert np.max(np.abs(values - ref)) > 0.01 * np.abs(ref).max()


def test_libcosim_run_is_not_trivial(paper, fmu_dir):
    """The comparison above is between moving signals: the command and the sensors vary."""
    sc = paper.replace({"simulation.duration": 1.0})
    params = start_values(sc)
    params["road"].pop("road.path")
    out = run_libcosim(fmu_paths(fmu_dir), params, sc.steps)
    assert np.std(out["control_command"][1]) > 10.0  # N
    assert np.std(out["measured_body_acceleration"][1]) > 0.1  # m/s^2
