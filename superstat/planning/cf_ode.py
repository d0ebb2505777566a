r"""Continuous-time mean-field law at any time t, by an implicit adaptive ODE solver.

The Boltzmann equations of the scenes (docs/theory.md §2.2, §10.2) for the
characteristic functions ``F_a(k, t)`` of the physical velocities,

.. math:: \partial_t F_a(k) = -F_a(k) + \sum_b w_{ab} F_a((1 - g_{ab}) k) F_b(g_{ab} k),

are carried in each species' own scaled variable ``kappa = k sqrt(v_a(t))``
(``v_a = <v_a^2>``, so the scaled law has unit variance), as the excess
``E_a`` over the Gaussian, ``G_a(kappa) = exp(-kappa^2/2) + kappa^2 E_a(kappa)``.
The variances obey the exact linear equations
``dv_a/dt = -v_a + sum_b w_ab [(1 - g_ab)^2 v_a + g_ab^2 v_b]`` (the partners
are independent and of zero mean), solved in closed form by a matrix
exponential; with ``rho_ab = v_b / v_a``, ``c_ab = (1 - g_ab)^2 + g_ab^2 rho_ab``
and the cooling rate ``lambda_a = 1 - sum_b w_ab c_ab``, the scaled equation
for the excess is, with ``x1 = |1 - g_ab| kappa`` and ``x2 = g_ab sqrt(rho_ab) kappa``,

.. math::

   \partial_t E_a = e^{-\kappa^2/2}\Big[\sum_b w_{ab}
       \frac{\mathrm{expm1}(\kappa^2 (1 - c_{ab})/2)}{\kappa^2} - \frac{\lambda_a}{2}\Big]
     + \sum_b w_{ab}\big[g^2\rho\, e^{-x_1^2/2} E_b(x_2)
       + (1-g)^2 e^{-x_2^2/2} E_a(x_1) + (1-g)^2 g^2 \rho\, \kappa^2 E_a(x_1) E_b(x_2)\big]
     - (1 - \lambda_a) E_a + \frac{\lambda_a}{2} \kappa E_a'(\kappa).

Every term is finite at ``kappa = 0`` with no division, and ``E_a(0) = 0``
(unit variance) is kept exactly. On the planner's grid (``kappa in [0, 40]``,
2001 points) ``E_a(x)`` is a four-point (cubic Lagrange) interpolation, even
in ``kappa`` at the left end and zero beyond the grid, and ``kappa E'`` a
fifth-order upwind difference (upwind: the scaling term carries values from
large to small ``kappa`` while the species cools). The resulting stiff system
(``A x 2001`` unknowns, a sparse Jacobian given in closed form) is integrated by
scipy's Radau IIA method (:class:`_Radau`). Away from the initial transient the law changes slowly
(algebraically, docs/theory.md §2.4), so the step grows in proportion to
``t`` and the cost to reach ``t`` grows like ``log t``; the number of
right-hand-side evaluations is reported (:func:`solve`).

This is the continuous-time (exact event scheme) law; the batch scheme's law
is its own discrete map (:func:`superstat.theory.batch_cf_step`) and is
iterated as such (:mod:`superstat.planning.predict`). Time ``t`` counts
collisions per particle.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from scipy import integrate, linalg, sparse

__all__ = ["K_MAX", "NUM", "Solution", "solve", "pure_gas_channels", "uses_discrete_map"]

K_MAX = 40.0
NUM = 2001
DK = K_MAX / (NUM - 1)
_KAPPA = np.arange(NUM) * DK
K_ODE = 32.0
STEP = 2
RTOL = 1e-7
ATOL = 1e-10


def uses_discrete_map(method: str) -> bool:
    """True for the batch scheme (its law is the discrete map's), False for the exact scheme."""
    from superstat.collisions.schemes import is_discrete

    return is_discrete(method)


class Solution(NamedTuple):
    """The law at each requested time.

    ``times``: the times (sorted as given); ``E``: ``(times, species, NUM)``
    excess over the Gaussian; ``var``: ``(times, species)`` variances relative
    to the first species'; ``nfev``: right-hand-side evaluations of the whole
    integration; ``njev``: Jacobian evaluations.
    """

    times: np.ndarray
    E: np.ndarray
    var: np.ndarray
    nfev: int
    njev: int

    def G(self, i: int = -1) -> np.ndarray:
        """``G_a(kappa)`` of every species at the ``i``-th time."""
        return np.exp(-0.5 * _KAPPA * _KAPPA)[None, :] + (_KAPPA * _KAPPA)[None, :] * self.E[i]


def _eq2_excess(kappa):
    """Excess over the Gaussian of Eq. (2)'s cf ``(1 + k) e^-k`` (0 at ``k = 0``)."""
    k2 = np.where(kappa > 0, kappa * kappa, 1.0)
    return np.where(kappa > 0, ((1.0 + kappa) * np.exp(-kappa) - np.exp(-0.5 * kappa**2)) / k2,
                    0.0)


def pure_gas_channels(r: float):
    """``(weight, g)`` of the pure gas: one species, ``g = (1 + r)/2``."""
    return ((1.0,),), (((1.0 + float(r)) / 2.0,),)


def _interp(x, num=NUM, dk=DK, points=4):
    """Indices ``(n, points)`` and weights of Lagrange interpolation (``points`` nodes) at ``x``.

    Arguments are taken as ``|x|`` (``G`` is even); near ``kappa = 0`` the
    stencil is shifted to stay on ``kappa >= 0`` (``E`` is smooth there but,
    with a ``|kappa|^3`` term in ``G``, has a kink at 0 as an even function);
    nodes beyond the grid carry ``E = 0``; a point beyond the grid gets
    all-zero weights.
    """
    x = np.abs(np.asarray(x, dtype=float))
    u = x / dk
    half = points // 2
    i = np.clip(np.floor(u).astype(np.int64), half - 1, num - 1 - half)
    offs = np.arange(1 - half, half + 1)
    t = u - i
    w = np.ones((t.size, points))
    for j, oj in enumerate(offs):
        for m, om in enumerate(offs):
            if m != j:
                w[:, j] *= (t - om) / (oj - om)
    idx = i[:, None] + offs[None, :]
    w = np.where(idx >= num, 0.0, w)
    w = np.where((u > num - 1)[:, None], 0.0, w)
    return np.minimum(idx, num - 1), w


def _interp_matrix(x, num=NUM, dk=DK, points=4):
    idx, w = _interp(x, num, dk, points)
    rows = np.repeat(np.arange(idx.shape[0]), points)
    return sparse.csr_matrix((w.ravel(), (rows, idx.ravel())), shape=(idx.shape[0], num))


def _fd_weights(offs):
    """Weights of the first derivative on the nodes ``offs`` (exact to degree ``len - 1``)."""
    offs = np.asarray(offs, dtype=float)
    V = np.array([offs**p for p in range(offs.size)])
    rhs = np.zeros(offs.size)
    rhs[1] = 1.0
    return np.linalg.solve(V, rhs)


@functools.lru_cache(maxsize=8)
def _upwind(sign: int, num: int = NUM, dk: float = DK):
    """``kappa d/dkappa`` by the fifth-order upwind-biased difference (six nodes, one more
    on the side the scaling term carries values from: ``sign = +1`` the right).

    At the left end the stencil is shifted to stay on ``kappa >= 0`` (one-sided);
    beyond the right end ``E = 0``.
    """
    base = np.arange(-2, 4) if sign > 0 else np.arange(-3, 3)
    rows, cols, vals = [], [], []
    kappa = np.arange(num) * dk
    for i in range(num):
        offs = base + max(0, -(i + base[0]))
        c = _fd_weights(offs) if offs[0] != base[0] else None
        if c is None:
            c = _fd_weights(base)
        j = i + offs
        keep = j < num
        rows.append(np.full(keep.sum(), i))
        cols.append(j[keep])
        vals.append(c[keep] / dk * kappa[i])
    return sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(num, num)
    )


class _System:
    """Right-hand side and Jacobian of the scaled equations for one scene."""

    def __init__(self, weight, g, var0, num, dk, balanced=True):
        self.num, self.dk = num, dk
        self.kappa = np.arange(num) * dk
        self.w = np.asarray(weight, dtype=float)
        self.g = np.asarray(g, dtype=float)
        self.A = self.w.shape[0]
        v0 = np.asarray(var0, dtype=float)
        self.v0 = v0 / v0.max()
        w, g = self.w, self.g
        # dv/dt = M v (exact)
        self.M = -np.eye(self.A) + np.diag(np.sum(w * (1.0 - g) ** 2, axis=1)) + w * g**2
        mu, U = np.linalg.eig(self.M)
        self.mu_max = float(np.max(mu.real))
        # distinct real eigenvalues (the rule for these Metzler matrices): closed form
        self._eig = None
        if np.all(np.isreal(mu)) and (self.A == 1 or np.min(np.abs(np.diff(np.sort(mu.real))))
                                      > 1e-9 * max(1.0, np.max(np.abs(mu)))):
            self._eig = (mu.real, U.real, np.linalg.inv(U.real) @ self.v0)
        k2 = self.kappa * self.kappa
        self.k2 = k2
        self.gauss = np.exp(-0.5 * k2)
        self.pairs = [(a, b) for a in range(self.A) for b in range(self.A) if w[a, b] > 0]
        # own-argument interpolation x1 = |1 - g| kappa: fixed in time
        self.P1 = {ab: _interp_matrix(abs(1.0 - g[ab]) * self.kappa, num, dk) for ab in self.pairs}
        self.e1 = {ab: np.exp(-0.5 * (1.0 - g[ab]) ** 2 * k2) for ab in self.pairs}
        self._P2 = {}
        self.nfev = 0
        self.njev = 0
        self.defect = None
        if self.A == 1 and balanced:
            # well balanced: Eq. (2) solves the pure gas's scaled equation for every r
            # (docs/theory.md §2.3), so the discrete right-hand side's value there (the
            # O(dk^4) interpolation error, about 1e-8) is removed. Without it the slowest
            # mode, of rate (1 - r^2)^2 / 8 (the flatness law of §2.4), amplifies it into
            # an offset of the limit of 3e-4 at r = 0.99 and 4e-3 at r = 0.999.
            self.defect = self.rhs(0.0, _eq2_excess(self.kappa))
            self.nfev = 0

    def var(self, t):
        """Variances at ``t`` divided by the largest (the scale is arbitrary)."""
        if self.A == 1:
            return np.ones(1)
        if self._eig is not None:
            mu, U, c = self._eig
            v = U @ (np.exp((mu - self.mu_max) * t) * c)
            return v / v.max()
        v = linalg.expm((self.M - self.mu_max * np.eye(self.A)) * t) @ self.v0
        return v / v.max()

    def _coeffs(self, t):
        v = self.var(t)
        rho = v[None, :] / v[:, None]
        c = (1.0 - self.g) ** 2 + self.g**2 * rho
        lam = 1.0 - np.sum(self.w * c, axis=1)
        return rho, c, lam

    def _partner(self, a, b, rho, matrix=False):
        """Interpolation at ``x2 = g sqrt(rho) kappa`` (indices and weights, or a sparse
        matrix) and ``exp(-x2^2/2)``."""
        key = (a, b, float(rho[a, b]), matrix)
        hit = self._P2.get(key)
        if hit is None:
            x2 = self.g[a, b] * math.sqrt(rho[a, b]) * self.kappa
            P = (_interp_matrix(x2, self.num, self.dk) if matrix
                 else _interp(x2, self.num, self.dk))
            hit = (P, np.exp(-0.5 * x2 * x2))
            if len(self._P2) > 64:
                self._P2.clear()
            self._P2[key] = hit
        return hit

    def rhs(self, t, y):
        self.nfev += 1
        E = y.reshape(self.A, self.num)
        rho, c, lam = self._coeffs(t)
        out = np.empty_like(E)
        k2 = self.k2
        safe = np.where(k2 > 0, k2, 1.0)
        for a in range(self.A):
            bracket = np.zeros(self.num)
            acc = np.zeros(self.num)
            for b in range(self.A):
                if self.w[a, b] == 0:
                    continue
                wab, g = self.w[a, b], self.g[a, b]
                s = 0.5 * (1.0 - c[a, b])
                bracket += wab * np.where(k2 > 0, np.expm1(k2 * s) / safe, s)
                Ea1 = self.P1[(a, b)] @ E[a]
                (idx2, w2), e2 = self._partner(a, b, rho)
                Eb2 = np.einsum("ij,ij->i", E[b][idx2], w2)
                g2r = g * g * rho[a, b]
                acc += wab * (g2r * self.e1[(a, b)] * Eb2 + (1.0 - g) ** 2 * e2 * Ea1
                              + (1.0 - g) ** 2 * g2r * k2 * Ea1 * Eb2)
            D = _upwind(1 if lam[a] >= 0 else -1, self.num, self.dk)
            out[a] = (self.gauss * (bracket - 0.5 * lam[a]) + acc
                      - (1.0 - lam[a]) * E[a] + 0.5 * lam[a] * (D @ E[a]))
            out[a, 0] = 0.0  # E(0) = 0: unit variance
        if self.defect is not None:
            out = out - self.defect.reshape(out.shape)
        return out.ravel()

    def jac(self, t, y):
        self.njev += 1
        n = self.num
        E = y.reshape(self.A, n)
        rho, _, lam = self._coeffs(t)
        k2 = self.k2
        blocks = [[sparse.csr_matrix((n, n)) for _ in range(self.A)] for _ in range(self.A)]
        keep = sparse.diags(np.concatenate([[0.0], np.ones(n - 1)]))  # row 0: E(0) = 0
        for a in range(self.A):
            D = _upwind(1 if lam[a] >= 0 else -1, n, self.dk)
            blocks[a][a] = blocks[a][a] + sparse.diags(np.full(n, lam[a] - 1.0)) + 0.5 * lam[a] * D
            for b in range(self.A):
                if self.w[a, b] == 0:
                    continue
                wab, g = self.w[a, b], self.g[a, b]
                P1 = self.P1[(a, b)]
                P2, e2 = self._partner(a, b, rho, matrix=True)
                Ea1, Eb2 = P1 @ E[a], P2 @ E[b]
                g2r = g * g * rho[a, b]
                cross = (1.0 - g) ** 2 * g2r * k2
                blocks[a][b] = blocks[a][b] + sparse.diags(
                    wab * (g2r * self.e1[(a, b)] + cross * Ea1)) @ P2
                blocks[a][a] = blocks[a][a] + sparse.diags(
                    wab * ((1.0 - g) ** 2 * e2 + cross * Eb2)) @ P1
        return sparse.bmat([[keep @ blk for blk in row] for row in blocks], format="csc")


def solve(weight, g, var0, times, *, rtol: float = RTOL, atol: float = ATOL,
          step: float = STEP, balanced: bool = True) -> Solution:
    """The scaled law of every species at each of ``times`` from a Gaussian start.

    ``weight[a][b]``: probability that a collision of an ``a`` particle is with
    a ``b`` particle (rows sum to 1); ``g[a][b]``: the fraction of the
    relative velocity it takes (``v_a' = (1 - g) v_a + g v_b``); ``var0``:
    initial variances ``<v_a^2>``. ``times``: positive, in collisions per
    particle. One integration to the largest time serves all of them.
    ``step``: the solver's grid is every ``step``-th node of the planner's
    grid up to ``K_ODE`` (the law is returned on the planner's whole grid, by
    six-point interpolation, zero excess beyond ``K_ODE``). ``balanced``: for one
    species, remove the discrete right-hand side's value at Eq. (2) (see
    ``_System``).

    Example::

        >>> w, g = pure_gas_channels(0.5)
        >>> sol = solve(w, g, (1.0,), [10.0, 1000.0])
        >>> abs(sol.G()[0][50] - 2.0 * math.exp(-1.0)) < 1e-6   # Eq. (2) at kappa = 1
        True
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if times.size == 0 or not np.all(np.isfinite(times)) or np.any(times <= 0):
        raise ValueError(f"times must be finite and > 0, got {times!r}")
    dk = DK * step
    num = int(round(K_ODE / dk)) + 1
    sys_ = _System(weight, g, var0, num, dk, balanced)
    A = sys_.A
    order = np.argsort(times)
    ts = times[order]
    sol = integrate.solve_ivp(sys_.rhs, (0.0, float(ts[-1])), np.zeros(A * num),
                              method=_Radau,
                              t_eval=ts, jac=sys_.jac, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"the mean-field equations did not integrate: {sol.message}")
    out = _interp_matrix(_KAPPA, num, dk, points=6)
    E = np.empty((times.size, A, NUM))
    var = np.empty((times.size, A))
    for j, i in enumerate(order):
        E[i] = (out @ sol.y[:, j].reshape(A, num).T).T
        v = sys_.var(float(ts[j]))
        var[i] = v / v[0]
    return Solution(times, E, var, int(sys_.nfev), int(sys_.njev))


class _Radau(integrate.Radau):
    """scipy's Radau IIA with its complex sparse LU done as a real one of twice the size.

    Each step factors ``MU_REAL/h I - J`` and the complex ``MU_COMPLEX/h I - J``;
    SuperLU's complex factorisation of a two-species Jacobian took 70 times the
    real one at the same fill (2.0 s against 0.03 s, 2-core x86 machine) and was
    nearly all of a species plan's time. ``(a + ib) I - J`` acting on ``x + iy``
    is the real system ``[[a I - J, -b I], [b I, a I - J]]``, whose LU took 0.2 s;
    the solution is the same to round-off (residual 1e-12). (BDF, real only, was
    7 times faster still for the Superelastic scene of docs/scenes.md but more than
    3 times slower for an impurity, and less accurate in the tail.)
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if sparse.issparse(self.J):
            self.lu, self.solve_lu = self._lu, self._solve_lu

    def _lu(self, A):
        from scipy.sparse.linalg import splu

        self.nlu += 1
        if not np.iscomplexobj(A.data):
            return splu(A)
        re, im = sparse.csc_matrix(A.real), sparse.csc_matrix(A.imag)
        return ("2n", splu(sparse.bmat([[re, -im], [im, re]], format="csc")))

    @staticmethod
    def _solve_lu(lu, b):
        if not isinstance(lu, tuple):
            return lu.solve(b)
        x = lu[1].solve(np.concatenate([b.real, b.imag]))
        n = b.shape[0]
        return x[:n] + 1j * x[n:]


HORIZON = 1.0e7
"""Every integration runs to at least this time (its cost grows like ``log t``, so a
long horizon costs little), and serves all earlier times by the solver's dense output."""


@functools.lru_cache(maxsize=32)
def _dense(weight, g, var0, horizon, rtol, atol, step):
    dk = DK * step
    num = int(round(K_ODE / dk)) + 1
    sys_ = _System(weight, g, var0, num, dk)
    sol = integrate.solve_ivp(sys_.rhs, (0.0, horizon), np.zeros(sys_.A * num),
                              method=_Radau,
                              dense_output=True, jac=sys_.jac, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"the mean-field equations did not integrate: {sol.message}")
    return sol.sol, sys_, _interp_matrix(_KAPPA, num, dk, points=6)


def law(weight, g, var0, t: float, *, rtol: float = RTOL, atol: float = ATOL,
        step: float = STEP):
    """``(G, var)`` at time ``t``: ``G`` ``(species, NUM)`` on the planner's grid, ``var`` the
    variances relative to the first species'.

    One integration per scene (to ``HORIZON``, or beyond it to the first
    ``21^j HORIZON >= 2 t``; cached) serves every
    ``t`` by the dense output of the Radau method. Arguments as in :func:`solve`
    (``weight``, ``g`` and ``var0`` as tuples).
    """
    t = float(t)
    if not (math.isfinite(t) and t > 0):
        raise ValueError(f"t must be finite and > 0, got {t!r}")
    # beyond HORIZON: the first 21^j HORIZON >= 2 t, so that every later time of one search
    # (the planner's grid ends at 1e8) shares one more integration
    horizon = HORIZON if t <= HORIZON else HORIZON * 21.0 ** math.ceil(
        math.log(2.0 * t / HORIZON, 21.0))
    dense, sys_, out = _dense(tuple(map(tuple, weight)), tuple(map(tuple, g)),
                              tuple(float(v) for v in var0), horizon, rtol, atol, float(step))
    y = dense(t).reshape(sys_.A, sys_.num)
    E = (out @ y.T).T
    v = sys_.var(t)
    G = np.exp(-0.5 * _KAPPA * _KAPPA)[None, :] + (_KAPPA * _KAPPA)[None, :] * E
    return G, v / v[0]


def evaluations(weight, g, var0, t_end: float, *, step: float = STEP) -> int:
    """Right-hand-side evaluations of one integration from 0 to ``t_end`` (a cost measure)."""
    return solve(weight, g, var0, [t_end], step=step).nfev
