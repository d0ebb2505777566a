"""Fast posterior of the window-sum classes: grid quadrature with the data as arguments.

The three classes of :mod:`superstat.models.window_sums` have two parameters
each, so their posteriors are computed by quadrature on a grid with the pieces
of :mod:`superstat.inference.grid` (its tensor grid in the whitened Laplace
coordinates, chunked evaluation, i.i.d. draws from the gridded density and
log mass), after a mode by Newton's method on a finite-difference stencil;
where the grid's faces hold mass, as for the skewed posterior of a short
series, the grid is re-centred and re-whitened by the moments of the gridded
density, then widened. The log prior and the pointwise log density are read
from the class's model function (:func:`_terms`: numpyro's potential of its
prior sites, and the law of its site ``Q``), traced once per class into a
compiled function whose data (the window sums, padded to a power of two) and
options (``k``, ``c``) are arguments. One compilation per class and size
bucket is then shared by every series of that bucket, instead of one per fit.
For more than 2048 windows the two quadrature classes tabulate their density
at 1024 points in log Q and interpolate it (4-point Lagrange;
:data:`TABLE_POINTS`; tested against the direct evaluation), 5 to 10 times
fewer evaluations.

Coordinates: ``(log n, log beta0)`` for the chi-square and inverse chi-square
classes, ``(mu, log s)`` for the log-normal class, with the Jacobians of the
transforms, i.e. numpyro's unconstrained coordinates of the same model
functions; the priors are those of the models (``n ~ Gamma(2, rate 0.1)``,
``log beta0 ~ Normal(log beta_guess, 3)``, ``mu ~ Normal(log beta_guess, 3)``,
``s ~ HalfNormal(3)``) and the likelihood of every window is the model's
(closed form, or 64-node Gauss-Hermite), multiplied by the composite weight
(docs/theory.md §7.2, §7.4). Tests check the log density against numpyro's
of the model functions, and the posterior against NUTS.

LOO by quadrature: the leave-one-window-out predictive density is the
importance-sampling identity ``p(Q_i | Q_-i) = 1 / E[1 / p(Q_i | theta)]``
with the expectation over the (weighted) posterior, the same identity that
PSIS-LOO estimates from draws (and with the same unweighted pointwise terms
that :func:`superstat.inference.fit` stores for arviz); here it is summed over
the nodes of the grid (every other node per axis: the trapezoid rule on a
smooth integrand, spacing 0.35 Laplace sd) instead of being estimated.

The noise of the weight (``weight_dof``): the composite weight is the ratio of the
model-based variance to a long-run variance estimated from the series with about ``nu``
degrees of freedom (:func:`superstat.inference.timeseries.long_run_tau`), so the true
weight is ``w_hat g`` with ``g ~ chi-square(nu)/nu`` (the estimate's law, read as the law of
the unknown ratio, as for a variance estimated from ``nu`` blocks). The posterior is then
the mixture over ``g`` of the posteriors of weight ``w_hat g``, each normalised: in the
Gaussian limit a bivariate Student t with ``nu`` degrees of freedom (docs/series.md,
"Langevin series"). All of them are computed on the same nodes (the log likelihood is the
log joint minus the log prior, divided by the weight), on a grid widened by the ratio of
the t's radius to the Gaussian's at tail mass :data:`WEIGHT_TAIL` (more nodes: the same
spacing for the chi-square class, a spacing larger by the square root of that ratio for
the two quadrature classes). The LOO densities stay those of the weight ``w_hat`` (the
lead tests carry the weight's noise themselves).
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from superstat.inference.grid import (
    FACE_DROP,
    _in_chunks,
    grid_draws,
    log_mass,
    whitened_nodes,
)

__all__ = ["CLASS_SITES", "GridFit", "grid_fit", "log_prior", "pointwise_loglik",
           "weight_nodes", "weight_stretch"]

CLASS_SITES = {"chi2": ("n", "beta0"), "inv_chi2": ("n", "beta0"), "lognormal": ("mu", "s")}
POINTS = {"chi2": 81, "inv_chi2": 41, "lognormal": 41}
"""Nodes per axis. Chi-square class (the posterior of n): cell width 0.175 sd at span 7,
the draws' variance exceeds the exact one by ``h^2/12``, 0.26% per axis. The two other
classes (their 64-node quadrature costs 64 times more per window): 0.35 sd, 1.0%."""
SPAN = 7.0
WEIGHT_NODES = 64
"""Nodes of the law of the composite weight's relative error (quantile midpoints of
chi-square(nu)/nu) when the posterior is integrated over it (:func:`grid_fit`'s
``weight_dof``); the 97.5% point of the mixture is within 0.3% of Student's t for nu >= 3."""
WEIGHT_TAIL = 1e-4
"""The grid of a weight-integrated posterior is widened so that the radius holding all but
this mass of the Gaussian posterior, scaled to the Student-t mixture's, fits in it."""
MAX_STRETCH = 4.0
LOO_STRIDE = {"chi2": 2, "inv_chi2": 1, "lognormal": 1}
"""LOO uses every other node per axis of the chi-square grid, every node of the others
(0.35 sd spacing: the trapezoid rule on a smooth integrand)."""


def _model(cls):
    from superstat.models import window_sums as ws

    return {"chi2": ws.chi2_window_sums, "inv_chi2": ws.inv_chi2_window_sums,
            "lognormal": ws.lognormal_window_sums}[cls]


def _prior(cls, z, g):
    """Log prior density of the class's model function at the unconstrained node ``z``
    (numpyro's coordinates, Jacobian included)."""
    from numpyro import handlers
    from numpyro.infer.util import potential_energy

    model = handlers.block(_model(cls), hide=["Q"])
    kw = {"k": 1.0, "beta_guess": g}
    return -potential_energy(model, (jnp.ones(1),), kw, dict(zip(CLASS_SITES[cls], z, strict=True)))


def _terms(cls, z, Q, k, c, g):
    """``[log prior, pointwise log densities of Q]`` at the unconstrained node ``z``: both
    read from the class's model function (:mod:`superstat.models.window_sums`), the one
    definition of its priors and of its window-sum law."""
    from numpyro import handlers
    from numpyro.infer.util import constrain_fn

    model = _model(cls)
    kw = {"k": k, "scale": c, "beta_guess": g}
    values = constrain_fn(model, (Q,), kw, dict(zip(CLASS_SITES[cls], z, strict=True)))
    site = handlers.trace(handlers.substitute(model, data=values)).get_trace(Q, **kw)["Q"]
    return jnp.concatenate([_prior(cls, z, g)[None], site["fn"].log_prob(Q)])


@partial(jax.jit, static_argnames=("cls",))
def _chunk(cls, Z, Q, k, c, g):
    """:func:`_terms` at a chunk of nodes: shape (len(Z), 1 + len(Q))."""
    return jax.vmap(lambda z: _terms(cls, z, Q, k, c, g))(Z)


@partial(jax.jit, static_argnames=("cls",))
def _chunk_table(cls, Z, Qt, idx, wts, k, c, g):
    """As :func:`_chunk`, the density tabulated at ``Qt`` and interpolated (4-point Lagrange
    in log Q) at the windows: ``idx`` the first of the 4 table points, ``wts`` their weights."""
    F = jax.vmap(lambda z: _terms(cls, z, Qt, k, c, g))(Z)
    ll = sum(F[:, 1 + idx + m] * wts[None, :, m] for m in range(4))
    return jnp.concatenate([F[:, :1], ll], axis=1)


def log_prior(cls, z, g):
    """Log prior density at nodes ``z`` (shape (..., 2)) in the unconstrained coordinates,
    Jacobians included: the model function's (:func:`_terms`)."""
    z = np.asarray(z, np.float64)
    flat = z.reshape(-1, 2)
    one = jnp.ones(1)
    out = _in_chunks(lambda Z: _chunk(cls, Z, one, 1.0, 1.0, float(g))[:, 0], flat, 4096,
                     fixed=True)
    return out.reshape(z.shape[:-1])


def pointwise_loglik(cls, Z, Q, k, c):
    """Unweighted pointwise log densities, shape ``(len(Z), len(Q))``."""
    return np.asarray(_chunk(cls, jnp.asarray(Z), jnp.asarray(Q), float(k), float(c), 1.0))[:, 1:]


TABLE_POINTS = 1024
"""Table size in log Q for the quadrature classes when there are more than twice as many
windows: 4-point Lagrange interpolation, error about ``3 h^4 F4 / 128`` per window (``F4``
the fourth derivative of the log density in log Q, ``h`` the range of log Q / 1021)."""


def _table(Q):
    """Table nodes in log Q (uniform, padded by one node on each side) and, per window,
    the first of its 4 interpolation nodes and their Lagrange weights."""
    t = np.log(Q)
    lo, hi = float(t.min()), float(t.max())
    G = TABLE_POINTS
    h = max(hi - lo, 1e-6) / (G - 3)
    tq = lo - h + h * np.arange(G)
    pos = (t - tq[0]) / h
    j = np.clip(np.floor(pos).astype(np.int64) - 1, 0, G - 4)
    x = pos - j  # in [1, 2] for interior points
    nodes = np.arange(4.0)
    w = np.ones((t.size, 4))
    for m in range(4):
        for q in range(4):
            if q != m:
                w[:, m] *= (x - nodes[q]) / (nodes[m] - nodes[q])
    return np.exp(tq), j, w


def to_model(cls, Z):
    """Grid coordinates to the model's unconstrained ones (shape (..., 2); numpy, or JAX
    for a JAX array).

    The inverse chi-square class is gridded in ``(log n, log b)`` with ``b = n beta0 /
    (n + 2)`` the mode of its beta law: a shear of ``(log n, log beta0)`` with unit
    Jacobian that straightens the curved ridge of its posterior (at small n a larger
    beta0 keeps the same mode). Other classes: the identity.
    """
    xp = jnp if isinstance(Z, jax.Array) else np
    Z = xp.asarray(Z, np.float64) if xp is np else Z
    if cls != "inv_chi2":
        return Z
    n = xp.exp(Z[..., 0])
    return xp.stack([Z[..., 0], Z[..., 1] - xp.log(n) + xp.log(n + 2.0)], axis=-1)


class _Evaluator:
    """Log joint (and the LOO accumulation) at any set of nodes, in chunks of one shape.

    The window sums are padded to a power of two (at least 64) and the chunk
    size is fixed by that size, so one compiled program per class and size
    bucket serves every call.
    """

    def __init__(self, cls, Q, k, c, weight, g):
        self.cls, self.k, self.c, self.w, self.g = cls, float(k), float(c), float(weight), g
        M = Q.size
        size = max(64, 1 << (M - 1).bit_length())
        Qp = np.ones(size)
        Qp[:M] = Q
        self.M, self.Qp = M, jnp.asarray(Qp)
        self.table = None
        per_node = size * (1 if cls == "chi2" else 64)
        if cls != "chi2" and M > 2 * TABLE_POINTS:
            Qt, j, w = _table(Qp)
            self.table = (jnp.asarray(Qt), jnp.asarray(j), jnp.asarray(w))
            per_node = TABLE_POINTS * 64 + 8 * size
        self.B = int(max(4, min(256 if cls == "chi2" else 32, 2 ** 23 // per_node)))

    def terms(self, Z):
        """(len(Z),) log priors and (len(Z), M) unweighted pointwise log densities."""
        if self.table is None:
            fn = partial(_chunk, self.cls, Q=self.Qp, k=self.k, c=self.c, g=self.g)
        else:
            fn = partial(_chunk_table, self.cls, Qt=self.table[0], idx=self.table[1],
                         wts=self.table[2], k=self.k, c=self.c, g=self.g)
        out = _in_chunks(lambda Zc: fn(Zc), to_model(self.cls, Z), self.B, fixed=True)
        return out[:, 0], out[:, 1:self.M + 1]

    def pointwise(self, Z):
        """(len(Z), M) unweighted pointwise log densities, chunk by chunk."""
        return self.terms(np.asarray(Z, np.float64))[1]

    def joint(self, Z, loo_rows=None):
        """Log joint and log prior at nodes ``Z``; with ``loo_rows`` (a boolean mask over
        ``Z``) also ``logsumexp_j (log joint_j - ll_ij)`` over the marked nodes, for every
        window i."""
        Z = np.asarray(Z, np.float64)
        lj = np.empty(Z.shape[0])
        pr = np.empty(Z.shape[0])
        acc = np.full(self.M, -np.inf) if loo_rows is not None else None
        for i in range(0, Z.shape[0], self.B):
            part = Z[i:i + self.B]
            pr_part, ll = self.terms(part)
            lj_part = pr_part + self.w * ll.sum(axis=1)
            lj_part = np.where(np.isfinite(lj_part), lj_part, -np.inf)
            lj[i:i + part.shape[0]] = lj_part
            pr[i:i + part.shape[0]] = pr_part
            if acc is not None:
                r = loo_rows[i:i + part.shape[0]] & np.isfinite(lj_part)
                if np.any(r):
                    t = lj_part[r][:, None] - ll[r]
                    mx = np.max(t, axis=0)
                    acc = np.logaddexp(acc, mx + np.log(np.sum(np.exp(t - mx), axis=0)))
        return lj, acc, pr


def _mode(ev, z0, scale0):
    """Newton ascent on the log joint with a 9-node finite-difference stencil.

    Returns the mode and the Hessian of minus the log joint there. The stencil
    step follows the current Laplace sd (half of it), steps that lower the log
    density are halved (backtracking), and the ascent stops when the Newton
    decrement is below 1e-3 (the mode only places the grid, which is re-framed
    by its own moments where needed).
    """
    off = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1],
                    [-1, -1]], np.float64)

    def terms(z, h):
        f = ev.joint(z[None, :] + off * h)[0]
        g = np.array([(f[1] - f[2]) / (2 * h[0]), (f[3] - f[4]) / (2 * h[1])])
        Haa = (f[1] - 2 * f[0] + f[2]) / h[0] ** 2
        Hbb = (f[3] - 2 * f[0] + f[4]) / h[1] ** 2
        Hab = (f[5] - f[6] - f[7] + f[8]) / (4 * h[0] * h[1])
        return f, g, -np.array([[Haa, Hab], [Hab, Hbb]])

    z = np.asarray(z0, np.float64)
    h = np.asarray(scale0, np.float64)
    f, g, A = terms(z, h)
    tries = 0
    while not np.all(np.isfinite(f)) and tries < 20:
        h, tries = 0.5 * h, tries + 1
        f, g, A = terms(z, h)
    best = None
    for _ in range(80):
        try:
            np.linalg.cholesky(A)
            step = np.linalg.solve(A, g)
            sd = np.sqrt(np.diag(np.linalg.inv(A)))
            dec = float(g @ step)
        except np.linalg.LinAlgError:
            sd = h / 0.5
            step = np.sign(g) * sd
            dec = np.inf
        if np.all(np.isfinite(A)) and dec < 1e-3:
            best = (z, A)
            break
        t = 1.0
        while True:
            zn = z + t * step
            hn = np.clip(0.5 * sd, 1e-5, 0.5) if t == 1.0 else h
            fn, gn, An = terms(zn, hn)
            if np.all(np.isfinite(fn)) and fn[0] >= f[0]:
                break
            t *= 0.5
            if t < 1e-4:  # the stencil is too coarse here: refine it at the same point
                h = 0.25 * h
                tries += 1
                if tries > 30:
                    raise RuntimeError(f"class {ev.cls}: no ascent of the log posterior from "
                                       f"{z}; use method='nuts'")
                f, g, A = terms(z, h)
                try:
                    step = np.linalg.solve(A, g)
                    sd = np.sqrt(np.abs(np.diag(np.linalg.inv(A))))
                except np.linalg.LinAlgError:
                    step = np.sign(g) * h
                t = 1.0
        z, f, g, A, h = zn, fn, gn, An, hn
    if best is None:
        try:
            np.linalg.cholesky(A)
        except np.linalg.LinAlgError:
            raise RuntimeError(f"class {ev.cls}: no mode of the log posterior found; "
                               "use method='nuts'") from None
        best = (z, A)
    return best


class GridFit:
    """Draws and LOO of one class fitted by :func:`grid_fit`.

    ``draws``: site -> array (2 chains, draws) of the constrained parameters
    (and ``beta0``, ``n_equiv`` for the log-normal class); ``loo_i``: pointwise
    leave-one-window-out log predictive densities; ``info``: mode, span, nodes.
    """

    __slots__ = ("cls", "draws", "loo_i", "info")

    def __init__(self, cls, draws, loo_i, info):
        self.cls, self.draws, self.loo_i, self.info = cls, draws, loo_i, info


def _start(cls, Q, k, c, g, n_mle):
    """Starting node and coordinate scales for the Newton ascent."""
    lb = np.log(k * c / Q)
    if cls == "chi2":
        return np.array([math.log(n_mle), math.log(g)]), np.array([0.1, 0.05])
    if cls == "inv_chi2":  # grid coordinates (log n, log of the mode of beta)
        return np.array([math.log(max(n_mle, 0.5)), math.log(g)]), np.array([0.1, 0.05])
    s2 = max(float(np.var(lb)) - 2.0 / k, 0.01)
    return np.array([float(np.mean(lb)), 0.5 * math.log(s2)]), np.array([0.05, 0.05])


def weight_stretch(nu) -> float:
    """Factor by which the grid is widened for a weight of ``nu`` degrees of freedom.

    The radius holding all but :data:`WEIGHT_TAIL` of a bivariate Student t with ``nu``
    degrees of freedom, ``sqrt(nu (p^(-2/nu) - 1))``, over the Gaussian's,
    ``sqrt(-2 log p)``; 1 for ``nu = inf``, at most :data:`MAX_STRETCH`.
    """
    if nu is None or not math.isfinite(nu):
        return 1.0
    p = WEIGHT_TAIL
    r_t = math.sqrt(nu * math.expm1(-2.0 * math.log(p) / nu))
    return float(min(MAX_STRETCH, max(1.0, r_t / math.sqrt(-2.0 * math.log(p)))))


def weight_nodes(nu) -> np.ndarray:
    """Relative weights ``g``: the :data:`WEIGHT_NODES` quantile midpoints of
    chi-square(nu)/nu (equal probabilities)."""
    from scipy.special import gammaincinv  # chi2.ppf(q, nu) = 2 P^-1(nu/2, q), without the
    # second-long import of scipy.stats on a first call

    q = (np.arange(WEIGHT_NODES) + 0.5) / WEIGHT_NODES
    return 2.0 * gammaincinv(0.5 * float(nu), q) / float(nu)


def _mixture_log_density(cls, nodes_model, lj, weight, nu, g, pr=None):
    """Log density (unnormalised) at the nodes of the posterior integrated over the noise of
    the weight: ``log mean_j p_j``, ``p_j`` the normalised posterior of weight ``weight g_j``
    (``pr``: the log prior at the nodes, when known)."""
    pr = log_prior(cls, nodes_model, g) if pr is None else pr
    ok = np.isfinite(lj)
    wl = np.where(ok, lj - pr, 0.0)
    gj = weight_nodes(nu)
    lc = pr[None, :] + gj[:, None] * wl[None, :]
    lc = np.where(ok[None, :], lc, -np.inf)
    mx = lc.max(axis=1, keepdims=True)
    log_z = mx + np.log(np.sum(np.exp(lc - mx), axis=1, keepdims=True))
    t = lc - log_z
    m2 = t.max(axis=0)
    return np.where(ok, m2 + np.log(np.mean(np.exp(t - m2), axis=0)), -np.inf)


def grid_fit(cls, Q, *, k, c, weight, beta_guess, n_mle=3.0, seed=0, num_samples=1000,
             points=None, span=SPAN, loo=True, weight_dof=None) -> GridFit:
    """The posterior of class ``cls`` given window sums ``Q`` by grid quadrature (module
    docstring); ``num_samples`` draws per chain, 2 chains (i.i.d. draws, split in two).

    ``weight_dof``: degrees of freedom ``nu`` of the estimate of ``weight``; when given
    (finite), the posterior is integrated over the weight's noise (module docstring) on a
    grid widened by :func:`weight_stretch`, with more nodes.
    """
    Q = np.asarray(Q, np.float64)
    stretch = weight_stretch(weight_dof)
    points = int(points or POINTS[cls])
    if stretch > 1.0:
        # the same spacing for the chi-square class; for the two quadrature classes (64
        # times dearer per node) a spacing larger by sqrt(stretch), at most 0.7 Laplace sd:
        # the trapezoid rule of the normalisers and of LOO stays exact to far below 1e-6 on
        # a smooth integrand of unit sd, and the draws' jitter adds h^2/12 to the variance
        more = stretch if cls == "chi2" else math.sqrt(stretch)
        points = 2 * int(math.ceil(0.5 * (points - 1) * more)) + 1
        span = span * stretch
    ev = _Evaluator(cls, Q, k, c, weight, float(beta_guess))
    z0, h0 = _start(cls, Q, k, c, beta_guess, n_mle)
    z_star, A = _mode(ev, z0, h0)
    L = np.linalg.cholesky(A)
    Linv_T = np.linalg.inv(L.T)
    sp = float(span)
    centre = z_star.copy()
    top0 = float(ev.joint(centre[None, :])[0][0])
    for attempt in range(5):
        # the faces first (4 (m - 1) nodes): is the frame wide enough?
        zz, on_face = whitened_nodes(points, sp, 2)
        face_lj = ev.joint(centre[None, :] + zz[on_face] @ Linv_T.T)[0]
        if top0 - float(face_lj.max()) >= FACE_DROP:
            break
        if attempt == 4:
            raise RuntimeError(f"class {cls}: the posterior reaches the grid's faces at span "
                               f"{sp:g} sd; use method='nuts'")
        if attempt < 2:
            # a skewed posterior (few effective windows): re-centre and re-whiten with the
            # moments of the density on a coarse grid of the present frame, widened by 1.5
            zc, _ = whitened_nodes(41, sp, 2)
            nc = centre[None, :] + zc @ Linv_T.T
            lc = ev.joint(nc)[0]
            top0 = max(top0, float(lc.max()))
            p = np.exp(lc - lc.max())
            p = p / p.sum()
            centre = p @ nc
            d = nc - centre
            Linv_T = np.linalg.cholesky((d * p[:, None]).T @ d * 2.25)
            L = np.linalg.inv(Linv_T).T
            top0 = max(top0, float(ev.joint(centre[None, :])[0][0]))
        else:
            sp *= 2.0
    keep = np.zeros(points, bool)
    keep[::LOO_STRIDE[cls]] = True
    loo_rows = (keep[:, None] & keep[None, :]).ravel() if loo else None
    nodes = centre[None, :] + zz @ Linv_T.T
    lj, acc, pr = ev.joint(nodes, loo_rows)
    h = 2.0 * sp / (points - 1)
    lp = lj if stretch == 1.0 else _mixture_log_density(
        cls, to_model(cls, nodes), lj, float(weight), float(weight_dof), float(beta_guess), pr)
    rng = np.random.default_rng([int(seed), 7])
    zd = grid_draws(rng, np.exp(lp - float(lp.max())), zz, h, 2 * num_samples)
    ud = to_model(cls, centre[None, :] + zd @ Linv_T.T)
    a, b = ud[:, 0], ud[:, 1]
    if cls == "lognormal":
        s = np.exp(b)
        draws = {"mu": a, "s": s, "beta0": np.exp(a + 0.5 * s * s),
                 "n_equiv": 2.0 / np.expm1(s * s)}
    else:
        draws = {"n": np.exp(a), "beta0": np.exp(b)}
    draws = {kk: v.reshape(2, num_samples) for kk, v in draws.items()}
    loo_i = None
    if loo:
        lz = lj[loo_rows]
        mz = float(lz.max())
        log_norm = mz + math.log(float(np.sum(np.exp(lz - mz))))
        loo_i = -(acc - log_norm)
    info = {"mode": [float(v) for v in z_star], "span": sp, "points": points,
            "weight_dof": None if stretch == 1.0 else float(weight_dof), "stretch": stretch,
            "evaluations": int(lj.size), "cell_sd": h, "log_evidence_grid": log_mass(lj, h, L)}
    return GridFit(cls, draws, loo_i, info)
