"""Precise integration (eqs. 26-39) against an independent block matrix exponential (Van Loan 1978)."""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from suspension_preview.core.cost import CostWeights, cost_matrices
from suspension_preview.core.discretize import discretize, precise_integration
from suspension_preview.core.vehicle import QuarterCar

RTOL = 1e-10  # the bound; both methods are accurate to ~1e-14 here


def van_loan(car, weights, ts):
    """F, G1, Z by one exponential; [[Q1, Q12], [Q12', Q21]] by the Van Loan exponential with u held."""
    A, B, E, _, _ = car.matrices()
    Q, N, R21, _ = cost_matrices(car, weights)
    n = 4
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n] = A
    M[:n, n:2 * n] = np.eye(n)
    M[n:2 * n, 2 * n:] = np.eye(n)
    X = scipy.linalg.expm(M * ts)
    F, G1, Z = X[:n, :n], X[:n, n:2 * n], X[:n, 2 * n:]
    # The held input as a state: s = [x; u], s' = [[A, B], [0, 0]] s; the cost weight on s.
    As = np.zeros((n + 1, n + 1))
    As[:n, :n], As[:n, n] = A, B
    Qs = np.zeros((n + 1, n + 1))
    Qs[:n, :n], Qs[:n, n], Qs[n, :n], Qs[n, n] = Q, N, N, R21
    V = np.zeros((2 * n + 2, 2 * n + 2))
    V[:n + 1, :n + 1], V[:n + 1, n + 1:], V[n + 1:, n + 1:] = -As.T, Qs, As
    Y = scipy.linalg.expm(V * ts)
    W = Y[n + 1:, n + 1:].T @ Y[:n + 1, n + 1:]
    return dict(F=F, G=G1 @ B, H=G1 @ E, Z=Z, Q1=W[:n, :n], Q12=W[:n, n], Q21=W[n, n])


def assert_close(name, ours, reference, rtol=RTOL):
    ours, reference = np.atleast_1d(ours), np.atleast_1d(reference)
    error = np.max(np.abs(ours - reference)) / np.max(np.abs(reference))
    assert error <= rtol, f"{name}: relative error {error:.2e} > {rtol:.0e}"


@pytest.mark.parametrize("ts", [0.001, 0.01, 0.02])
def test_paper_car_matches_van_loan(ts):
    car, weights = QuarterCar(), CostWeights()
    disc = discretize(car, weights, ts)
    ref = van_loan(car, weights, ts)
    for name in ("F", "G", "H", "Z", "Q1", "Q12", "Q21"):
        assert_close(name, getattr(disc, name), ref[name])


# Van Loan's reference loses digits as ||A Ts|| grows (its exp(-A'Ts) block grows and cancels);
# over these road-vehicle ranges it stays accurate to ~1e-12, and a stiffer case is checked by
# quadrature below.
@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    ms=st.floats(100.0, 2000.0), mu=st.floats(20.0, 100.0), ks=st.floats(5e3, 1e5),
    cs=st.floats(0.0, 3e3), kt=st.floats(5e4, 4e5), ts=st.sampled_from([0.001, 0.002, 0.005, 0.01]),
    rho1=st.floats(1.0, 1e3), rho2=st.floats(0.0, 1e4), rho3=st.floats(0.0, 1e4),
)
def test_any_car_matches_van_loan(ms, mu, ks, cs, kt, ts, rho1, rho2, rho3):
    car = QuarterCar(ms, mu, ks, cs, kt)
    weights = CostWeights(rho1, rho2, rho3, 1e-4)
    disc = discretize(car, weights, ts)
    ref = van_loan(car, weights, ts)
    for name in ("F", "G", "H", "Q1", "Q12", "Q21"):
        assert_close(name, getattr(disc, name), ref[name])


def test_stiff_car_matches_quadrature():
    """A light, stiff wheel at Ts = 0.02 s (||A Ts|| ~ 100): the cost integrals against adaptive
    quadrature of the integrand with expm(A t), to 1e-12 relative."""
    car, weights, ts = QuarterCar(100.0, 10.0, 12268.0, 2062.0, 52127.0), CostWeights(99.0, 52.0, 9.0, 1e-4), 0.02
    disc = discretize(car, weights, ts)
    A, B, _, _, _ = car.matrices()
    Q, N, R21, _ = cost_matrices(car, weights)
    M = np.zeros((8, 8))
    M[:4, :4], M[:4, 4:] = A, np.eye(4)

    def integrand(t):
        X = scipy.linalg.expm(M * t)
        F, G = X[:4, :4], X[:4, 4:] @ B
        return np.concatenate([(F.T @ Q @ F).ravel(), F.T @ Q @ G + F.T @ N, [G @ Q @ G + 2 * G @ N + R21]])

    values, _ = scipy.integrate.quad_vec(integrand, 0.0, ts, epsabs=0.0, epsrel=1e-14)
    assert_close("Q1", disc.Q1, values[:16].reshape(4, 4), rtol=1e-12)
    assert_close("Q12", disc.Q12, values[16:20], rtol=1e-12)
    assert_close("Q21", disc.Q21, values[20], rtol=1e-12)


def test_free_masses_are_analytic():
    """Without stiffness and damping (below the schema's bounds: the state matrix of the paper's car with
    those terms set to 0) the car is two free masses pushed apart by u:
    G = [Ts^2/2 (1/ms + 1/mu), -Ts^2/(2 mu), Ts/ms, -Ts/mu]."""
    car, ts = QuarterCar(), 0.01
    ms, mu = car.sprung_mass, car.unsprung_mass
    A, B, _, _, _ = car.matrices()
    A[2:, :] = 0.0  # no spring, damper or tire force
    _, G1, _, _, _, _ = precise_integration(A, np.zeros((4, 4)), ts)
    expected = np.array([ts**2 / 2 * (1 / ms + 1 / mu), -ts**2 / (2 * mu), ts / ms, -ts / mu])
    assert_close("G", G1 @ B, expected, rtol=1e-12)
    assert discretize(car, CostWeights(), ts).Q22 == pytest.approx(1e-4 * ts, rel=1e-15)


def test_paper_typo_q34_is_fixed():
    """q34 = -rho1 cs^2 / ms^2 (the paper prints -rho1 cs / ms^2)."""
    Q, _, _, _ = cost_matrices(QuarterCar(), CostWeights())
    assert Q[2, 3] == pytest.approx(-300.0 * 1000.0**2 / 250.0**2, rel=1e-15)
