"""The LQG of the augmented system through its structure: a plant-sized LQG plus two shift registers.

The dense design (:func:`~.lqg.lqg_gains` with ``method="dense"``) solves the control and the filter
DARE of eqs. 44-48 on the whole augmented state, ``n = 4 + l + Np + 1``, in O(n^3). Both reduce to
4 x 4 DAREs of the sampled car, plus recursions along the command chain (length l) and the road
chain (length Np + 1); this module solves them that way, in O(m^2 (l + Np)) (m = 4 + l) for the
control side and O(n) for the filter side, and assembles the same ``Kc, Ke, Pc, Pe`` (writing out the
dense ``Pc`` and ``Pe`` is O(n^2); nothing is O(n^3)). J of eq. 51 is then
:func:`~.lqg.performance_index` on them: it reads ``Pc``'s last diagonal element, ``Ga' Pc Ga`` and
``Kc Pe Kc'``.

Notation: ``xa = [s; w]`` with ``s = [x; u(k-l) .. u(k-1)]`` (m = 4 + l) and ``w = [w1(k) .. w1(k+Np)]``
(p = Np + 1), ``Fa = [[Fss, h e0'], [0, S]]`` with ``h = [H; 0]`` and ``S`` the shift ``(S w)_i = w_{i+1}``,
``Ga = [Gs; 0]``, the cost ``s'Qss s + 2 s'Ns u + Ra u^2`` (``Ns`` is ``Q12`` when l = 0, else 0).

Control (departs from eqs. 44-45, which solve the n x n DARE)
    Split ``Pc = [[Pss, Psw], [Psw', Pww]]``. The road chain is exogenous and unweighted, so the
    ``ss`` block of the DARE is the DARE of ``(Fss, Gs, Qss, Ra, Ns)`` alone. That one is an
    input-delay LQ problem: ``u(k)`` first acts on ``[t_(k+l), t_(k+l+1)]``, so with ``z(k) = x(k+l)``
    (predicted from ``s``: ``z = T s``, ``T = [F^l, F^(l-1) G, .., G]``) it is the delay-free problem
    ``(F, G, Q1, Q21 + Q22, cross Q12)`` -- the l = 0 problem -- with the 4 x 4 solution ``P0`` and gain
    ``K0``. Hence ``Kc_s = K0 T`` and ``Pss = T' P0 T + sum_(j<l) [Xj; ej]' [[Q1, Q12], [Q12', Q21]] [Xj; ej]``,
    the costs of the first l steps that ``s`` alone decides (``Xj = [F^j, F^(j-1) G, .., G, 0 ..]``:
    ``x(k+j)`` from ``s``; ``ej`` picks ``u(k-l+j)``). ``r = Ra + Gs' Pss Gs = Q21 + Q22 + G' P0 G``.
    The ``sw`` block obeys the Stein equation ``Psw = Acl' (Pss h e0' + Psw S)``, ``Acl = Fss - Gs Kc_s``;
    as ``S`` shifts, its columns are ``Psw[:, j] = v(j+1)`` with ``v(0) = Pss h``, ``v(j+1) = Acl' v(j)``
    (the classic preview-gain recursion), and ``Kc_w[j] = Gs' v(j) / r``. The ``ww`` block obeys
    ``Pww = S' Pww S + T`` with ``T = e0 a' + a~ e0' - r Kc_w Kc_w'``, ``a_j = h' v(j)`` (``a~``: ``a`` with
    its first element 0): ``Pww[i, j] = Pww[i-1, j-1] - r Kc_w[i] Kc_w[j]`` from the first row
    ``Pww[0, j] = a_j - r Kc_w[0] Kc_w[j]``; eq. 51 needs its last diagonal element only,
    ``h' Pss h - r |Kc_w|^2``.

Filter (departs from eqs. 47-48, which solve the n x n DARE)
    Past commands are known exactly; a road sample is read once by the look-ahead sensor, when it
    is the newest element of the chain, and reaches the car only when it leaves the chain; the car's
    sensors at ``k`` do not depend on ``w1(k)`` or later. So the one-step predictor's ``Pe`` has a zero
    command block, a zero cross block between the car and the road chain, and a diagonal road
    block: ``c = Wa Veta / (Wa + Veta)`` on every element already read, ``Wa`` on the newest
    (``Wa = Rw/Ts``, ``Veta = R_eta/Ts``, per-sample variances). The car's block ``Pxx`` is the 4 x 4
    predictor DARE of ``(F, C, c H H', Vv)`` (``C, Vv`` the car sensors' rows of ``Ca`` and block of
    ``Va``): the road rate reaches the car with the variance ``c`` left after its reading (for
    Np = 0 it is read in the same update, which the one-step predictor also uses).
    **Without the look-ahead sensor** (``lookahead = false``, Np = 0) nothing reads ``w1(k)``: its
    prediction stays 0, its error is the fresh white noise itself, independent of the car's error,
    so the same form holds with ``c = Wa``: ``Pe = diag(Pxx, 0, Wa)`` and ``Ke``'s road row is 0.
    Since ``Cs Pe Cs' + Vs`` is block diagonal (car sensors, look-ahead), the predictor gain of
    any subset of the channels, ``Fa Pe Cs' (Cs Pe Cs' + Vs)^-1`` (eq. 47), is computed from ``Pxx`` and
    the road diagonal in O(n): :func:`predictor_gain`.

:func:`structure_of` says whether an :class:`~.augment.AugmentedSystem` has the layout all this
assumes (every one :func:`~.augment.augment` builds has; a hand-changed one may not, and is then
solved dense). When scipy cannot solve one of the 4 x 4 DAREs in floating point (extreme corners of
the parameter box), :func:`~.lqg.lqg_gains` tries the dense ones before it gives up; the converse
happens too (a corner whose dense filter DARE fails is designed here). Agreement with the dense
design is tested to 1e-9 (gains, Pc, Pe, the controller's step matrix, every subset's predictor
gain) and 1e-10 (J) over 44 designs.
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..common.readonly import read_only
from .vehicle import SENSORS

_PLANT = 4


@dataclass(frozen=True)
class Blocks:
    """The car-sized pieces of an augmented system (SI units as in :class:`~.augment.AugmentedSystem`).

    F : (4, 4), G, H : (4,)        the sampled car (force, road rate)
    Q1 : (4, 4), Q12 : (4,), R0 : float   delay-free cost ``x'Q1 x + 2 x'Q12 v + R0 v^2`` of the force v in effect
    C : (2, 4), Vv : (2, 2)        the car sensors' rows (state part) and noise covariance
    Wa, Veta : float               per-sample variances of the newest road element and of the look-ahead noise
                                   (``Veta`` None without the look-ahead sensor)
    """

    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Q1: np.ndarray
    Q12: np.ndarray
    R0: float
    C: np.ndarray
    Vv: np.ndarray
    Wa: float
    Veta: float


def structure_of(system):
    """The :class:`Blocks` of ``system`` if its matrices have the layout of :func:`~.augment.augment`
    exactly (shift blocks, zero blocks, one road input, a look-ahead noise uncorrelated with the car's
    sensors), else None."""
    s = system
    l, n, iu, iw = s.delay_steps, s.dimension, s.command_index, s.road_index
    F, H = s.Fa[:_PLANT, :_PLANT], s.Fa[:_PLANT, iw]
    G = s.Fa[:_PLANT, iu] if l else s.Ga[:_PLANT]
    Q1 = s.Qa[:_PLANT, :_PLANT]
    Q12 = s.Qa[:_PLANT, iu] if l else s.Na[:_PLANT]
    R0 = float(s.Qa[iu, iu] + s.Ra) if l else float(s.Ra)
    k = len(SENSORS)
    blocks = Blocks(F=F, G=G, H=H, Q1=Q1, Q12=Q12, R0=R0, C=s.Ca[:k, :_PLANT], Vv=s.Va[:k, :k], Wa=float(s.Wa),
                    Veta=float(s.Va[k, k]) if s.lookahead else None)
    Fa, Ga, Qa, Na = np.zeros((n, n)), np.zeros(n), np.zeros((n, n)), np.zeros(n)
    Fa[:_PLANT, :_PLANT], Fa[:_PLANT, iw] = F, H
    road = np.arange(iw, n - 1)
    Fa[road, road + 1] = 1.0  # the road chain's shift
    Qa[:_PLANT, :_PLANT] = Q1
    if l:
        Fa[:_PLANT, iu] = G
        chain = np.arange(iu, iw - 1)
        Fa[chain, chain + 1] = 1.0  # the command chain's shift
        Ga[iw - 1] = 1.0
        Qa[:_PLANT, iu], Qa[iu, :_PLANT], Qa[iu, iu] = Q12, Q12, s.Qa[iu, iu]
    else:
        Ga[:_PLANT] = G
        Na[:_PLANT] = Q12
    Ca = np.zeros_like(s.Ca)
    Ca[:k, :_PLANT] = blocks.C
    if l:
        Ca[:k, iu] = s.Ca[:k, iu]  # the force in effect, u(k-l), in the body acceleration
    if s.lookahead:
        Ca[k, n - 1] = 1.0
    va = s.Va.copy()
    va[:k, :k] = 0.0
    if s.lookahead:
        va[k, k] = 0.0
    disc = s.disc  # :meth:`~.augment.AugmentedSystem.transition` steps with these
    same = (np.array_equal(disc.F, F) and np.array_equal(disc.G, G) and np.array_equal(disc.H, H)
            and np.array_equal(Fa, s.Fa) and np.array_equal(Ga, s.Ga) and np.array_equal(Qa, s.Qa)
            and np.array_equal(Na, s.Na) and np.array_equal(Ca, s.Ca) and not va.any())
    return blocks if same else None


def control(system, blocks, solve_dare):
    """``Kc (n,)`` and ``Pc (n, n)`` of the control DARE (eqs. 44-45) through the structure.

    ``solve_dare(a, b, q, r, s)`` solves a DARE (scipy's signature); it is called once, on 4 x 4.
    """
    b = blocks
    l, p, m = system.delay_steps, system.preview_steps + 1, system.road_index
    F, G = b.F, b.G
    G2 = G[:, None]
    P0 = solve_dare(F, G2, b.Q1, np.array([[b.R0]]), b.Q12[:, None])
    P0G = P0 @ G
    r = b.R0 + float(G @ P0G)
    K0 = (P0G @ F + b.Q12) / r
    # X[j] (4, m): x(k+j) from s, j = 0 .. l; X[l] is the prediction T.
    X = np.zeros((l + 1, _PLANT, m))
    X[0, :, :_PLANT] = np.eye(_PLANT)
    for j in range(l):
        X[j + 1] = F @ X[j]
        X[j + 1, :, _PLANT + j] = G
    T = X[l]
    Kc_s = K0 @ T
    Pss = T.T @ P0 @ T
    if l:
        first = X[:l]  # the first l steps, decided by s alone
        stacked = first.reshape(l * _PLANT, m)
        Pss += stacked.T @ np.matmul(b.Q1, first).reshape(l * _PLANT, m)  # sum_j Xj' Q1 Xj
        cross = (b.Q12 @ first).T  # column j: Xj' Q12, in the column of u(k-l+j)
        Pss[:, _PLANT:] += cross
        Pss[_PLANT:, :] += cross.T
        Pss[np.arange(_PLANT, m), np.arange(_PLANT, m)] += float(system.Qa[_PLANT, _PLANT])
        Pss = 0.5 * (Pss + Pss.T)
    Fss = system.Fa[:m, :m]
    Gs = system.Ga[:m]
    Acl_T = (Fss - np.outer(Gs, Kc_s)).T
    # v(j) = Acl'^j Pss h, j = 0 .. p: the road chain's Stein recursion.
    V = np.empty((p + 1, m))
    V[0] = Pss[:, :_PLANT] @ b.H
    for j in range(p):
        V[j + 1] = Acl_T @ V[j]
    Kc_w = V[:p] @ Gs / r
    a = V[:p, :_PLANT] @ b.H  # h' v(j)
    n = system.dimension
    Pc = np.empty((n, n))
    Pc[:m, :m] = Pss
    Pc[:m, m:] = V[1:].T
    Pc[m:, :m] = V[1:]
    Pww = Pc[m:, m:]  # filled row by row, the lower triangle by symmetry
    Pww[0] = a - r * Kc_w[0] * Kc_w
    Pww[1:, 0] = Pww[0, 1:]
    for i in range(1, p):
        Pww[i, i:] = Pww[i - 1, i - 1:p - 1] - r * Kc_w[i] * Kc_w[i:]
        Pww[i + 1:, i] = Pww[i, i + 1:]
    return np.concatenate([Kc_s, Kc_w]), Pc


def road_variances(system, blocks):
    """Diagonal of ``Pe``'s road block (m^2/s^2): ``c`` on the p - 1 elements already read, ``Wa`` on the newest."""
    b = blocks
    p = system.preview_steps + 1
    d = np.full(p, b.Wa if b.Veta is None else b.Wa * b.Veta / (b.Wa + b.Veta))
    d[-1] = b.Wa
    return d


def filter_covariance(system, blocks, solve_dare):
    """``Pe (n, n)``, the one-step predictor's error covariance (eqs. 47-48), through the structure:
    ``diag(Pxx, 0, road_variances)``; ``solve_dare`` is called once, on 4 x 4."""
    b = blocks
    road = road_variances(system, b)
    seen = b.Wa if b.Veta is None else b.Wa * b.Veta / (b.Wa + b.Veta)  # what reaches the car
    Pxx = solve_dare(b.F.T, b.C.T, seen * np.outer(b.H, b.H), b.Vv, None)
    n, iw = system.dimension, system.road_index
    Pe = np.zeros((n, n))
    Pe[:_PLANT, :_PLANT] = 0.5 * (Pxx + Pxx.T)
    Pe[np.arange(iw, n), np.arange(iw, n)] = road
    return Pe


def predictor_gain(system, Pe, channels=None):
    """Predictor gain ``Fa Pe Cs' (Cs Pe Cs' + Vs)^-1`` (eq. 47) of a ``Pe`` of the structured form, in O(n).

    Reads only ``Pe``'s car block and the diagonal of its road block; ``channels`` as in
    :func:`~.lqg.predictor_gain` (bool mask or indices of ``Ca``'s rows; default all). Returns
    (n, len(channels)), read-only.
    """
    Cs, Vs = system.Ca, system.Va
    if channels is not None:
        Cs, Vs = Cs[channels], Vs[np.ix_(channels, channels)]
    iw = system.road_index
    PeCt = np.zeros((system.dimension, Cs.shape[0]))
    PeCt[:_PLANT] = Pe[:_PLANT, :_PLANT] @ Cs[:, :_PLANT].T
    PeCt[iw:] = np.diagonal(Pe)[iw:, None] * Cs[:, iw:].T
    innovation = Cs[:, :_PLANT] @ PeCt[:_PLANT] + Cs[:, iw:] @ PeCt[iw:] + Vs
    gain = scipy.linalg.solve(innovation, PeCt.T, assume_a="pos")  # (k, n): rows are K' rows
    # Fa (n, k) through the shift structure: the columns of the gain as a batch of states.
    return read_only(system.transition(gain, np.zeros(gain.shape[0])).T)
