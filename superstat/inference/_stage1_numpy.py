r"""Stage 1 of the two-stage fit in NumPy: per-ensemble likelihoods and damped Newton.

The negative log-likelihoods of :func:`superstat.inference.ensemble_fit._neg_loglik`
(the same formulas term by term, float64), with their exact gradients and
Hessians in the 2-dimensional unconstrained coordinates ``theta`` of each
ensemble, vectorised over the ensembles: no JAX tracing, no compilation. All
functions take ``theta`` of shape ``(E, 2)`` and return ``(f, g, H)`` of shapes
``(E,)``, ``(E, 2)``, ``(E, 2, 2)``.

**Binned likelihoods** (``"student_t"``, ``"chi2"``). The bins of
:func:`models.observations.ensemble_histograms`: ``B`` equal bins
``[a_b, c_b]`` of ``u = arctan(x / s_e)``, ``s_e`` the ensemble's median
``|x|``. With the 6-point Gauss-Legendre nodes ``u_bk = m_b + h_b t_k``
(``m_b``, ``h_b`` the bin's midpoint and half-width; weights ``w_k``),
``x_bk = s_e tan u_bk`` and the log Jacobian ``J_bk = log s_e - 2 log cos u_bk``,
the log probability of bin ``b`` is

.. math::

    \ell_b = \log h_b + \log \sum_k w_k \exp(l(x_{bk}; \theta) + J_{bk}),
    \qquad -\log L = -\sum_{b:\,n_b > 0} n_b \ell_b ,

``n_b`` the counts. With ``pi_bk`` the softmax weights of the terms of bin
``b``, its derivatives are the weighted moments of the node derivatives,

.. math::

    \nabla \ell_b = \sum_k \pi_{bk} \nabla l_{bk}, \qquad
    \nabla^2 \ell_b = \sum_k \pi_{bk} (\nabla^2 l_{bk} + \nabla l_{bk} \nabla l_{bk}^T)
                     - \nabla \ell_b \nabla \ell_b^T .

The node log densities and their derivatives, analytic:

- Student-t, ``theta = (log n, log s)``, ``q = x^2 / (s^2 n)``, ``r = q / (1 + q)``,
  ``D = psi((n+1)/2) - psi(n/2)``, ``D' = psi'((n+1)/2) - psi'(n/2)``:
  ``l = -(n+1)/2 log(1+q) - log s - log(n pi)/2 - lgamma(n/2) + lgamma((n+1)/2)``;
  ``l_1 = -n/2 log(1+q) + (n+1) r / 2 - 1/2 + n D / 2``, ``l_2 = (n+1) r - 1``;
  ``l_11 = -n/2 log(1+q) + n r - (n+1) r (1-r) / 2 + n D / 2 + n^2 D' / 4``,
  ``l_12 = n r - (n+1) r (1-r)``, ``l_22 = -2 (n+1) r (1-r)``.
- Gamma (chi-square of ``beta``), ``theta = (log n, log beta0)``, shape
  ``a = n/2``, rate ``a / beta0``, ``t = x / beta0``:
  ``l = (a-1) log x - a t - lgamma(a) + a log(a / beta0)``;
  ``l_1 = a (log t - t + 1 + log a - psi(a))``, ``l_2 = a (t - 1)``;
  ``l_11 = l_1 + a (1 - a psi'(a))``, ``l_12 = a (t - 1)``, ``l_22 = -a t``.

**Truncated Lorentzian tail** (``"tail"``), exact likelihood of the ``K``
speeds above ``xmin``, ``theta = (log(sigma - 1/2), logit(b / xmin^2))``:

.. math::

    -\log L = \sigma \sum_i \log(1 + x_i^2 / b) + K \log Z(\sigma, b),

``log Z`` of :func:`models.tail.lorentzian_tail_log_norm`:
``(1 - 2 sigma) log xmin + sigma log b - log(2 sigma - 1)
+ (1/2 - sigma) log(1 + vartheta) + log F``, ``vartheta = b / xmin^2``,
``F = sum_{j<64} T_j``, ``T_0 = 1``,
``T_{j+1} = T_j (1/2 + j)(sigma - 1/2 + j) y / ((sigma + 1/2 + j)(j + 1))``,
``y = vartheta / (1 + vartheta)``. The series is differentiated term by term:
``d log T_j / d sigma = sum_{i<j} [1/(sigma - 1/2 + i) - 1/(sigma + 1/2 + i)]``,
``d log T_j / d log y = j``; then the chain rule through ``sigma = 1/2 + e^{theta_1}``,
``vartheta = expit(theta_2)``, ``log y = -log(2 + e^{-theta_2})``.

**Optimiser**: the damped Newton iteration of the JAX solver, 60 steps from
the common start: ``lambda = 1.01 max(0, -lambda_min(H)) + 1e-9 |tr H|``,
``step = (H + lambda I)^{-1} g``, scaled so that no coordinate moves more than
1, ``theta <- theta - step``. The 2 x 2 eigenvalues and solves are closed-form,
so an ensemble whose iterate is not finite stays not finite (and is reported
not converged) without stopping the others.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import special

__all__ = ["binned_nll", "tail_nll", "damped_newton", "solve_stage1", "N_NEWTON"]

N_NEWTON = 60
_HYP_TERMS = 64
_LOG_PI = math.log(math.pi)


def _nodes(edges):
    """Gauss-Legendre nodes of every bin: ``u`` (B, 6), ``log h_b`` (B,), ``log w_k`` (6,)."""
    from superstat.models.observations import _GL_NODES, _GL_WEIGHTS

    a, c = edges[:-1], edges[1:]
    half = 0.5 * (c - a)
    mid = 0.5 * (c + a)
    u = mid[:, None] + half[:, None] * _GL_NODES[None, :]
    return u, np.log(half), np.log(_GL_WEIGHTS)


def _student_t_nodes(th, x):
    """Node log densities of the Student-t and their derivatives in ``(log n, log s)``.

    ``th`` (E, 2), ``x`` (E, M). Returns ``l`` (E, M), ``l1`` (E, M, 2), ``l2`` (E, M, 3)
    (the Hessian's ``11, 12, 22`` entries).
    """
    n = np.exp(th[:, 0])[:, None]
    s = np.exp(th[:, 1])[:, None]
    y = x / s
    q = y**2.0 / n
    L = np.log1p(q)
    omr = 1.0 / (1.0 + q)
    r = q * omr
    z = (np.log(s) + 0.5 * np.log(n) + 0.5 * _LOG_PI
         + special.gammaln(0.5 * n) - special.gammaln(0.5 * (n + 1.0)))
    l = -0.5 * (n + 1.0) * L - z
    D = special.digamma(0.5 * (n + 1.0)) - special.digamma(0.5 * n)
    D1 = special.polygamma(1, 0.5 * (n + 1.0)) - special.polygamma(1, 0.5 * n)
    rr = r * omr
    g1 = -0.5 * n * L + 0.5 * (n + 1.0) * r - 0.5 + 0.5 * n * D
    g2 = (n + 1.0) * r - 1.0
    h11 = -0.5 * n * L + n * r - 0.5 * (n + 1.0) * rr + 0.5 * n * D + 0.25 * n * n * D1
    h12 = n * r - (n + 1.0) * rr
    h22 = -2.0 * (n + 1.0) * rr
    return l, np.stack([g1, g2], -1), np.stack([h11, h12, h22], -1)


def _gamma_nodes(th, x):
    """Node log densities of ``Gamma(n/2, rate n / (2 beta0))`` and their derivatives in
    ``(log n, log beta0)``; shapes as :func:`_student_t_nodes`."""
    n = np.exp(th[:, 0])[:, None]
    beta0 = np.exp(th[:, 1])[:, None]
    a = 0.5 * n
    rate = 0.5 * n / beta0
    logx = np.log(x)
    l = (a - 1.0) * logx - rate * x - (special.gammaln(a) - a * np.log(rate))
    t = x / beta0
    g1 = a * (logx - th[:, 1][:, None] - t + 1.0 + np.log(a) - special.digamma(a))
    g2 = a * (t - 1.0)
    h11 = g1 + a * (1.0 - a * special.polygamma(1, a))
    return l, np.stack([g1, g2], -1), np.stack([h11, g2, -a * t], -1)


def binned_nll(kind, th, edges, counts, scale, *, coord="arctan"):
    """Binned negative log-likelihood of each ensemble, its gradient and Hessian.

    ``kind``: ``"student_t"`` or ``"chi2"``; ``th`` (E, 2); ``edges`` (B + 1,);
    ``counts`` (E, B); ``scale`` (E,). Equations: module docstring.
    """
    if coord != "arctan":
        raise ValueError(f"the NumPy stage 1 bins in arctan(x / s), got coord={coord!r}")
    th = np.asarray(th, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.float64)
    scale = np.asarray(scale, dtype=np.float64)
    u, log_half, log_w = _nodes(np.asarray(edges, dtype=np.float64))
    B, K = u.shape
    E = th.shape[0]
    uf = u.reshape(-1)
    s = scale[:, None]
    x = s * np.tan(uf)[None, :]
    logj = np.log(s) - 2.0 * np.log(np.cos(uf))[None, :]
    nodes = _student_t_nodes if kind == "student_t" else _gamma_nodes
    l, l1, l2 = nodes(th, x)
    lt = (l + logj).reshape(E, B, K) + log_w[None, None, :]
    mx = np.max(lt, axis=2, keepdims=True)
    mx = np.where(np.isfinite(mx), mx, 0.0)
    ex = np.exp(lt - mx)
    tot = np.sum(ex, axis=2, keepdims=True)
    lp = log_half[None, :] + np.log(tot[..., 0]) + mx[..., 0]  # (E, B)
    pi = ex / tot  # (E, B, K)
    l1 = l1.reshape(E, B, K, 2)
    l2 = l2.reshape(E, B, K, 3)
    gb = np.einsum("ebk,ebki->ebi", pi, l1)
    m2 = np.einsum("ebk,ebki->ebi", pi, l2)
    m2 = m2 + np.stack([
        np.einsum("ebk,ebk->eb", pi, l1[..., 0] ** 2),
        np.einsum("ebk,ebk->eb", pi, l1[..., 0] * l1[..., 1]),
        np.einsum("ebk,ebk->eb", pi, l1[..., 1] ** 2),
    ], -1)
    hb = m2 - np.stack([gb[..., 0] ** 2, gb[..., 0] * gb[..., 1], gb[..., 1] ** 2], -1)
    pos = counts > 0
    w = np.where(pos, counts, 0.0)
    f = -np.sum(np.where(pos, counts * lp, 0.0), axis=1)
    g = -np.einsum("eb,ebi->ei", w, np.where(pos[..., None], gb, 0.0))
    h = -np.einsum("eb,ebi->ei", w, np.where(pos[..., None], hb, 0.0))
    return f, g, _sym(h)


def _sym(h):
    """(E, 3) entries ``11, 12, 22`` -> (E, 2, 2)."""
    return np.stack([np.stack([h[:, 0], h[:, 1]], -1), np.stack([h[:, 1], h[:, 2]], -1)], -2)


def _log_f_series(sigma, y):
    """``log F`` of the Pfaff series and its derivatives in ``sigma`` and ``eta = log y``.

    Returns ``(logF, d_sigma, d_eta, d_sigma_sigma, d_sigma_eta, d_eta_eta)``, each (E,).
    """
    j = np.arange(_HYP_TERMS, dtype=np.float64)[None, :]
    s = sigma[:, None]
    ratio = (0.5 + j) * (s - 0.5 + j) / ((s + 0.5 + j) * (j + 1.0)) * y[:, None]
    T = np.concatenate([np.ones((sigma.size, 1)), np.cumprod(ratio, axis=-1)[:, :-1]], -1)
    da = 1.0 / (s - 0.5 + j) - 1.0 / (s + 0.5 + j)  # d log ratio_j / d sigma
    d2a = -1.0 / (s - 0.5 + j) ** 2 + 1.0 / (s + 0.5 + j) ** 2
    zero = np.zeros((sigma.size, 1))
    a1 = np.concatenate([zero, np.cumsum(da, axis=-1)[:, :-1]], -1)  # d log T_j / d sigma
    a2 = np.concatenate([zero, np.cumsum(d2a, axis=-1)[:, :-1]], -1)
    F = np.sum(T, axis=-1)
    Fs = np.sum(T * a1, axis=-1) / F
    Fe = np.sum(T * j, axis=-1) / F
    Fss = np.sum(T * (a1 * a1 + a2), axis=-1) / F - Fs * Fs
    Fse = np.sum(T * a1 * j, axis=-1) / F - Fs * Fe
    Fee = np.sum(T * j * j, axis=-1) / F - Fe * Fe
    return np.log(F), Fs, Fe, Fss, Fse, Fee


def tail_nll(th, x, xmin):
    """Exact truncated-Lorentzian negative log-likelihood, gradient and Hessian.

    ``th`` (E, 2) ``(log(sigma - 1/2), logit(b / xmin^2))``; ``x`` (E, K), the
    speeds above ``xmin``, ``nan`` for padding. Equations: module docstring.
    """
    th = np.asarray(th, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    xmin = float(xmin)
    eps = np.exp(th[:, 0])
    sigma = 0.5 + eps
    b = xmin * xmin / (1.0 + np.exp(-th[:, 1]))
    vt = b / (xmin * xmin)  # vartheta = expit(theta_2)
    omv = special.expit(-th[:, 1])  # 1 - vartheta
    y = vt / (1.0 + vt)
    lam = np.log(b)
    ok = np.isfinite(x)
    K = np.sum(ok, axis=1).astype(np.float64)
    xf = np.where(ok, x, 2.0 * xmin)
    q = xf * xf / b[:, None]
    L = np.log1p(q)
    r = q / (1.0 + q)
    A = np.sum(np.where(ok, L, 0.0), axis=1)
    A_l = -np.sum(np.where(ok, r, 0.0), axis=1)  # d A / d log b
    A_ll = np.sum(np.where(ok, r * (1.0 - r), 0.0), axis=1)
    logF, Fs, Fe, Fss, Fse, Fee = _log_f_series(sigma, y)
    P = np.log1p(vt)
    log_z = ((1.0 - 2.0 * sigma) * math.log(xmin) + sigma * lam - np.log(2.0 * sigma - 1.0)
             + (0.5 - sigma) * P + logF)
    f = sigma * A + K * log_z
    # derivatives in theta_2 (primes) of log b, log(1 + vartheta), log y
    lam1 = omv
    lam2 = -vt * omv
    dv = vt * omv  # d vartheta / d theta_2
    P1 = dv / (1.0 + vt)
    P2 = (1.0 - 2.0 * vt - vt * vt) / (1.0 + vt) ** 2 * dv
    eta1 = 1.0 - 2.0 * y
    eta2 = -2.0 * y * eta1
    A1 = A_l * lam1
    A2 = A_ll * lam1 * lam1 + A_l * lam2
    # G(sigma, theta_2) and its derivatives
    G_s = A + K * (-2.0 * math.log(xmin) + lam - 2.0 / (2.0 * sigma - 1.0) - P + Fs)
    G_ss = K * (4.0 / (2.0 * sigma - 1.0) ** 2 + Fss)
    G_sp = A1 + K * (lam1 - P1 + Fse * eta1)
    G_p = sigma * A1 + K * (sigma * lam1 + (0.5 - sigma) * P1 + Fe * eta1)
    G_pp = sigma * A2 + K * (sigma * lam2 + (0.5 - sigma) * P2 + Fee * eta1 * eta1 + Fe * eta2)
    # chain rule through sigma = 1/2 + exp(theta_1)
    g = np.stack([eps * G_s, G_p], -1)
    h = np.stack([eps * eps * G_ss + eps * G_s, eps * G_sp, G_pp], -1)
    return f, g, _sym(h)


def _newton_step(g, H):
    """The damped, shifted Newton step of every ensemble (closed-form 2 x 2 algebra)."""
    a, b, c = H[:, 0, 0], H[:, 0, 1], H[:, 1, 1]
    w_min = 0.5 * (a + c) - np.hypot(0.5 * (a - c), b)
    lam = np.maximum(0.0, -w_min) * 1.01 + 1e-9 * np.abs(a + c)
    a, c = a + lam, c + lam
    det = a * c - b * b
    step = np.stack([(c * g[:, 0] - b * g[:, 1]) / det, (a * g[:, 1] - b * g[:, 0]) / det], -1)
    big = np.max(np.abs(step), axis=1)
    return step * np.minimum(1.0, 1.0 / big)[:, None]


def damped_newton(fgh, th0, n_iter: int = N_NEWTON):
    """``n_iter`` damped Newton steps of every ensemble from ``th0`` (2,) or (E, 2).

    ``fgh(theta) -> (f, g, H)``. Returns ``(theta, H, g)`` at the last iterate.
    """
    th = np.array(th0, dtype=np.float64)
    with np.errstate(all="ignore"):
        for _ in range(n_iter):
            _, g, H = fgh(th)
            th = th - _newton_step(g, H)
        _, g, H = fgh(th)
    return th, H, g


def solve_stage1(kind, th0, *data, n_iter: int = N_NEWTON):
    """Stage-1 optimum of every ensemble: ``(theta, H, g)``, as the JAX solver returns.

    ``data``: ``(x, xmin)`` for ``kind="tail"``, else ``(edges, counts, scale)``.
    """
    if kind == "tail":
        x, xmin = data
        E = np.shape(x)[0]
        fgh = lambda th: tail_nll(th, x, xmin)  # noqa: E731
    else:
        edges, counts, scale = data
        E = np.shape(counts)[0]
        fgh = lambda th: binned_nll(kind, th, edges, counts, scale)  # noqa: E731
    th0 = np.broadcast_to(np.asarray(th0, dtype=np.float64), (E, 2))
    return damped_newton(fgh, th0, n_iter)
