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
speeds above ``xmin``, ``theta = (log(sigma - 1/2), log(b / xmin^2))`` (``b``
unbounded: for Eq. (2) ``b = 1`` at every threshold):

.. math::

    -\log L = \sigma \sum_i \log(1 + x_i^2 / b) + K \log Z(\sigma, b),
    \qquad \log Z = \tfrac12 \log b + \kappa(\sigma, y),

``y = b / (b + xmin^2) = expit(theta_2)`` in ``(0, 1)``, ``z = 1 - y``. The
normaliser is an incomplete beta function: with ``x = sqrt(b) tan(phi)`` and
``w = cos^2(phi)``, ``int_xmin^inf (1 + x^2/b)^-sigma dx
= (sqrt(b) / 2) B(y; sigma - 1/2, 1/2)``
(:func:`models.tail.lorentzian_tail_log_norm`). Two exact forms of
``kappa = log(B(y; sigma - 1/2, 1/2) / 2)``:

- ``y <= Y_SWITCH = 0.97`` (direct): ``kappa = (sigma - 1/2) log y - log(2 sigma - 1)
  + log F``, ``F = 2F1(1/2, sigma - 1/2; sigma + 1/2; y) = sum_{j<1024} T_j``,
  ``T_0 = 1``, ``T_{j+1} = T_j (1/2 + j)(sigma - 1/2 + j) y / ((sigma + 1/2 + j)(j + 1))``;
  the ratio of the positive terms is below ``y``, so the truncation error is
  below ``y^1024 / (1 - y) < 1e-12`` relative;
- ``y > Y_SWITCH`` (complement, ``B(y; a, 1/2) = B(a, 1/2) - B(z; 1/2, a)``):
  ``kappa = log(P - C)``, ``P = (sqrt(pi)/2) Gamma(sigma - 1/2) / Gamma(sigma)``,
  ``C = sqrt(z) y^(sigma - 1/2) Gs``, ``Gs = 2F1(sigma, 1; 3/2; z) = sum_{j<256} t_j``,
  ``t_{j+1} = t_j (sigma + j) z / (3/2 + j)``; ``z < 0.03``, and ``P - C`` loses
  no precision while ``(sigma - 1/2) z`` is below about 20 (sigma up to about
  600; beyond, the law is a Gaussian to the data's precision).

For ``b <= xmin^2`` (``y <= 1/2``) the direct form is the Pfaff series that
the model used when ``b`` was bounded by ``xmin^2``. Both series are
differentiated term by term: ``d log T_j / d sigma = sum_{i<j} [1/(sigma - 1/2 + i)
- 1/(sigma + 1/2 + i)]``, ``d log T_j / d log y = j``, ``d log t_j / d sigma
= sum_{i<j} 1/(sigma + i)``, ``d log t_j / d log z = j``; then the chain rule
through ``sigma = 1/2 + e^{theta_1}``, ``d log y / d theta_2 = z``,
``d log z / d theta_2 = -y``, ``log b = 2 log xmin + theta_2``.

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

__all__ = ["binned_nll", "tail_nll", "tail_log_kappa", "damped_newton", "solve_stage1",
           "N_NEWTON", "Y_SWITCH"]

N_NEWTON = 60
Y_SWITCH = 0.97  # y = b / (b + xmin^2) above which kappa is computed from the complement
DIRECT_TERMS = 1024
COMPLEMENT_TERMS = 256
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


def _series_moments(T, a1, a2, j):
    """``log S`` of ``S = sum_j T_j`` and its derivatives from those of ``log T_j``.

    ``a1``, ``a2``: first and second derivatives of ``log T_j`` in ``sigma``; the
    other variable enters ``log T_j`` as ``j`` times its log. Returns
    ``(log S, d_s, d_e, d_ss, d_se, d_ee)``.
    """
    F = np.sum(T, axis=-1)
    Fs = np.sum(T * a1, axis=-1) / F
    Fe = np.sum(T * j, axis=-1) / F
    Fss = np.sum(T * (a1 * a1 + a2), axis=-1) / F - Fs * Fs
    Fse = np.sum(T * a1 * j, axis=-1) / F - Fs * Fe
    Fee = np.sum(T * j * j, axis=-1) / F - Fe * Fe
    return np.log(F), Fs, Fe, Fss, Fse, Fee


def _log_f_series(sigma, y, terms: int = DIRECT_TERMS):
    """``log F`` of the direct series and its derivatives in ``sigma`` and ``eta = log y``.

    Returns ``(logF, d_sigma, d_eta, d_sigma_sigma, d_sigma_eta, d_eta_eta)``, each (E,).
    """
    j = np.arange(terms, dtype=np.float64)[None, :]
    s = sigma[:, None]
    ratio = (0.5 + j) * (s - 0.5 + j) / ((s + 0.5 + j) * (j + 1.0)) * y[:, None]
    T = np.concatenate([np.ones((sigma.size, 1)), np.cumprod(ratio, axis=-1)[:, :-1]], -1)
    da = 1.0 / (s - 0.5 + j) - 1.0 / (s + 0.5 + j)  # d log ratio_j / d sigma
    d2a = -1.0 / (s - 0.5 + j) ** 2 + 1.0 / (s + 0.5 + j) ** 2
    zero = np.zeros((sigma.size, 1))
    a1 = np.concatenate([zero, np.cumsum(da, axis=-1)[:, :-1]], -1)  # d log T_j / d sigma
    a2 = np.concatenate([zero, np.cumsum(d2a, axis=-1)[:, :-1]], -1)
    return _series_moments(T, a1, a2, j)


def _log_g_series(sigma, z, terms: int = COMPLEMENT_TERMS):
    """``log Gs``, ``Gs = 2F1(sigma, 1; 3/2; z)``, and its derivatives in ``sigma``, ``log z``."""
    j = np.arange(terms, dtype=np.float64)[None, :]
    s = sigma[:, None]
    ratio = (s + j) / (1.5 + j) * z[:, None]
    T = np.concatenate([np.ones((sigma.size, 1)), np.cumprod(ratio, axis=-1)[:, :-1]], -1)
    zero = np.zeros((sigma.size, 1))
    a1 = np.concatenate([zero, np.cumsum(1.0 / (s + j), axis=-1)[:, :-1]], -1)
    a2 = np.concatenate([zero, np.cumsum(-1.0 / (s + j) ** 2, axis=-1)[:, :-1]], -1)
    return _series_moments(T, a1, a2, j)


def tail_log_kappa(sigma, th2):
    """``kappa = log(B(y; sigma - 1/2, 1/2) / 2)``, ``y = expit(th2)``, and its derivatives.

    ``log Z = log(xmin) + th2 / 2 + kappa`` (module docstring). Returns
    ``(kappa, k_s, k_t, k_ss, k_st, k_tt)``, each (E,), the derivatives in
    ``sigma`` and ``th2``.
    """
    sigma = np.asarray(sigma, dtype=np.float64)
    th2 = np.asarray(th2, dtype=np.float64)
    y = special.expit(th2)
    z = special.expit(-th2)
    log_y = -np.logaddexp(0.0, -th2)
    log_z = -np.logaddexp(0.0, th2)
    out = [np.full(sigma.shape, np.nan) for _ in range(6)]
    direct = ~(y > Y_SWITCH)
    if np.any(direct):
        s, yy, ly, zz = sigma[direct], y[direct], log_y[direct], z[direct]
        logF, Fs, Fe, Fss, Fse, Fee = _log_f_series(s, yy)
        a = s - 0.5
        vals = (
            a * ly - np.log(2.0 * a) + logF,
            ly - 1.0 / a + Fs,
            (a + Fe) * zz,
            1.0 / (a * a) + Fss,
            zz * (1.0 + Fse),
            -(a + Fe) * yy * zz + Fee * zz * zz,
        )
        for o, v in zip(out, vals, strict=True):
            o[direct] = v
    comp = ~direct
    if np.any(comp):
        s, yy, ly, zz, lz = sigma[comp], y[comp], log_y[comp], z[comp], log_z[comp]
        a = s - 0.5
        logG, Gs, Ge, Gss, Gse, Gee = _log_g_series(s, zz)
        # log P and its sigma-derivatives (P depends on sigma only)
        logP = 0.5 * _LOG_PI - math.log(2.0) + special.gammaln(a) - special.gammaln(s)
        P1 = special.digamma(a) - special.digamma(s)
        P2 = special.polygamma(1, a) - special.polygamma(1, s)
        # log C = log(z)/2 + a log y + log Gs: derivatives in (sigma, th2)
        logC = 0.5 * lz + a * ly + logG
        C1 = ly + Gs
        C2 = 0.5 * (-yy) + a * zz + Ge * (-yy)
        C11 = Gss
        C12 = zz + Gse * (-yy)
        C22 = -(0.5 + a) * yy * zz + Gee * yy * yy - Ge * yy * zz
        rho = np.exp(logC - logP)  # C / P in (0, 1)
        kappa = logP + np.log1p(-rho)
        # d kappa = (P dlogP - C dlogC) / (P - C)
        w = 1.0 / (1.0 - rho)  # P / (P - C)
        v = rho * w  # C / (P - C)
        k1 = w * P1 - v * C1
        k2 = -v * C2
        k11 = w * (P2 + P1 * P1) - v * (C11 + C1 * C1) - k1 * k1
        k12 = -v * (C12 + C1 * C2) - k1 * k2
        k22 = -v * (C22 + C2 * C2) - k2 * k2
        for o, val in zip(out, (kappa, k1, k2, k11, k12, k22), strict=True):
            o[comp] = val
    return tuple(out)


def tail_nll(th, x, xmin):
    """Exact truncated-Lorentzian negative log-likelihood, gradient and Hessian.

    ``th`` (E, 2) ``(log(sigma - 1/2), log(b / xmin^2))``; ``x`` (E, K), the
    speeds above ``xmin``, ``nan`` for padding. Equations: module docstring.
    """
    th = np.asarray(th, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    xmin = float(xmin)
    eps = np.exp(th[:, 0])
    sigma = 0.5 + eps
    lam = 2.0 * math.log(xmin) + th[:, 1]  # log b
    b = np.exp(lam)
    ok = np.isfinite(x)
    K = np.sum(ok, axis=1).astype(np.float64)
    xf = np.where(ok, x, 2.0 * xmin)
    q = xf * xf / b[:, None]
    L = np.log1p(q)
    r = q / (1.0 + q)
    A = np.sum(np.where(ok, L, 0.0), axis=1)
    A_l = -np.sum(np.where(ok, r, 0.0), axis=1)  # d A / d log b
    A_ll = np.sum(np.where(ok, r * (1.0 - r), 0.0), axis=1)
    kap, k_s, k_t, k_ss, k_st, k_tt = tail_log_kappa(sigma, th[:, 1])
    log_z = 0.5 * lam + kap
    f = sigma * A + K * log_z
    # G(sigma, theta_2) and its derivatives (d log b / d theta_2 = 1)
    G_s = A + K * k_s
    G_ss = K * k_ss
    G_sp = A_l + K * k_st
    G_p = sigma * A_l + K * (0.5 + k_t)
    G_pp = sigma * A_ll + K * k_tt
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
