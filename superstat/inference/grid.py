"""Posterior by quadrature on a grid: deterministic, for models of up to three parameters.

For a model with ``d <= 3`` scalar latent sites (Beck's marginal Eq. (12) has
two, ``n`` and ``log_scale``), the posterior density can be evaluated
everywhere that matters instead of sampled. In numpyro's unconstrained
coordinates ``u`` (the potential ``U(u) = -log p(u | data)`` includes the
Jacobians of the transforms):

1. the mode ``u*`` by a trust-region Newton method on ``U`` (the exact
   gradient by JAX, the Hessian by central differences of it), started at
   the prior medians and accepted when the Newton decrement is below
   :data:`NEWTON_TOL`, and the Cholesky factor ``H = L L^T`` of the Hessian
   there;
2. a tensor grid of ``m`` points per axis in the whitened coordinates
   ``z = L^T (u - u*)``, ``z in [-span, span]^d`` (span in posterior sds of
   the Laplace approximation), and ``U`` on every node: ``m^d`` evaluations
   of the likelihood, O(n_bins) each with binned data, vectorised (one
   compiled call);
3. the span doubled (up to twice) while the density on the grid's faces is
   above ``exp(-FACE_DROP)`` of its peak, so the grid holds the posterior's
   mass whatever its skewness;
4. draws: a node with probability proportional to ``exp(-U)`` (the cell's
   mass to second order), plus a uniform offset within its cell. The draws
   are i.i.d. from that piecewise-constant density, whose variance exceeds
   the exact one by ``h^2 / 12`` per whitened axis (cell width
   ``h = 2 span / (m - 1)``; 3.3e-3 of the variance, 0.17% of the sd, at
   the default ``m`` for ``d = 2``), and whose mean is exact to ``O(h^2)``.

The log evidence ``log p(data) = log(sum_nodes exp(-U) h^d / det L)`` comes
with it (of the binned data when the likelihood is binned). No chain, no
warm-up, no r_hat: the draws are split into ``num_chains`` groups only so
the summaries have the shape of the other methods'.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from scipy import optimize

__all__ = ["grid_posterior", "laplace", "whitened_nodes", "grid_draws", "log_mass", "GridError",
           "DEFAULT_POINTS", "FACE_DROP", "MAX_DIMS", "NEWTON_TOL", "CHUNK_ELEMENTS"]

MAX_DIMS = 3
DEFAULT_POINTS = {1: 401, 2: 81, 3: 41}
"""Nodes per axis by dimension: cell widths 0.035, 0.175, 0.35 sd at span 7."""
FACE_DROP = 20.0
"""The grid is wide enough when ``U`` on its faces is this far above its minimum."""


NEWTON_TOL = 1e-6
"""The mode is accepted when ``g^T H^-1 g`` (twice the second-order gap to the minimum of U)
is below this."""
CHUNK_ELEMENTS = 2**23
"""The nodes are evaluated in chunks of at most this many (node, likelihood term) pairs, so the
memory of the batch stays bounded (about 64 MB per temporary array in float64) whatever N."""


class GridError(RuntimeError):
    """The grid cannot hold the posterior: no mode, no curvature, or mass on its faces."""


def _terms(obs) -> int:
    """Likelihood terms per evaluation: the bins of binned data, else the points."""
    from superstat.models.observations import _GL_NODES, Binned, Weighted

    if isinstance(obs, Weighted):
        return _terms(obs.data)
    if isinstance(obs, Binned):
        return int(np.size(obs.counts)) * len(_GL_NODES)  # quadrature nodes per bin
    return int(np.size(obs))


def _in_chunks(fn, u: np.ndarray, chunk: int, *, fixed: bool = False) -> np.ndarray:
    """``fn`` (vectorised over rows) on the rows of ``u``, ``chunk`` rows at a time; the last
    chunk is padded so that one compiled shape serves every call (``fixed``: also a single
    chunk, so that calls with any number of rows share it)."""
    n = u.shape[0]
    if n <= chunk and not fixed:
        return np.asarray(fn(jnp.asarray(u)), np.float64)
    pad = (-n) % chunk
    up = np.concatenate([u, np.repeat(u[-1:], pad, axis=0)]) if pad else u
    out = [np.asarray(fn(jnp.asarray(up[i:i + chunk])), np.float64)
           for i in range(0, up.shape[0], chunk)]
    return np.concatenate(out)[:n]


def _holds_tracer(constraint) -> bool:
    return any(isinstance(v, jax.core.Tracer) for v in vars(constraint).values())


def _potential(model, obs, kw, key):
    """``(U(params), postprocess(params), start)`` in numpyro's unconstrained coordinates.

    Start: each latent site at its prior median (numpyro's ``init_to_median``),
    mapped to the unconstrained space, in one compiled call (an eager trace
    compiles every operation of the model separately, seconds on a CPU); the
    supports are read during that trace, or, where one depends on traced
    values, from an eager trace.
    """
    from numpyro import handlers
    from numpyro.distributions import biject_to
    from numpyro.infer.initialization import init_to_median
    from numpyro.infer.util import get_potential_fn

    found = {}

    def probe(k, data):
        seeded = handlers.substitute(handlers.seed(model, k), substitute_fn=init_to_median)
        tr = handlers.trace(seeded).get_trace(data, **kw)
        latent = {n: v for n, v in tr.items() if v["type"] == "sample" and not v["is_observed"]}
        found.clear()
        found.update({n: v["fn"].support for n, v in latent.items()})
        return {n: biject_to(v["fn"].support).inv(v["value"]) for n, v in latent.items()}

    start = jax.jit(probe)(key, obs)
    if any(_holds_tracer(c) for c in found.values()):
        start = probe(key, obs)  # eager: the supports are concrete
    inv = {n: biject_to(c) for n, c in found.items()}
    pot, post = get_potential_fn(model, inv, replay_model=True, model_args=(obs,),
                                 model_kwargs=dict(kw))
    return pot, post, start


def _fd_hessian(value_and_grad, u, rel=1e-5):
    """Hessian of U at ``u`` by central differences of its exact gradient (symmetrised)."""
    d = u.size
    H = np.empty((d, d))
    for i in range(d):
        h = rel * max(1.0, abs(float(u[i])))
        e = np.zeros(d)
        e[i] = h
        gp = np.asarray(value_and_grad(jnp.asarray(u + e))[1], np.float64)
        gm = np.asarray(value_and_grad(jnp.asarray(u - e))[1], np.float64)
        H[:, i] = (gp - gm) / (2.0 * h)
    return 0.5 * (H + H.T)


def _mode(value_and_grad, u0):
    """Minimise U: trust-region Newton (finite-difference Hessians of the exact gradient)."""
    def fun(u):
        val, g = value_and_grad(jnp.asarray(u))
        return float(val), np.asarray(g, np.float64)

    return optimize.minimize(
        fun, np.asarray(u0, np.float64), jac=True,
        hess=lambda u: _fd_hessian(value_and_grad, np.asarray(u)),
        method="trust-exact", options={"gtol": 1e-10, "maxiter": 200},
    )


def laplace(value_and_grad, u0):
    """Step 1 of the module docstring: ``(u*, L, U(u*), decrement)``, the mode of ``U`` from
    ``u0``, the Cholesky factor of the Hessian there (``H = L L^T``) and the Newton decrement
    ``g^T H^-1 g``. ``value_and_grad(u)`` returns ``(U(u), grad U(u))``. Raises
    :class:`GridError` when the Hessian is not positive definite or the decrement is not
    below :data:`NEWTON_TOL`."""
    res = _mode(value_and_grad, u0)
    u_star = res.x
    H = _fd_hessian(value_and_grad, u_star)
    try:
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        raise GridError(
            "method='grid': the log posterior has no positive curvature at its mode "
            f"(Hessian eigenvalues {np.linalg.eigvalsh(H)}); use 'nuts'"
        ) from None
    val, g = value_and_grad(jnp.asarray(u_star))
    g = np.asarray(g, np.float64)
    decrement = float(g @ np.linalg.solve(H, g))  # Newton decrement^2: U(u*) - min U, to 2nd order
    if not decrement < NEWTON_TOL:
        raise GridError(
            f"method='grid': no mode found (Newton decrement^2 {decrement:.3g} after "
            f"{res.nit} iterations: {res.message}); use 'nuts'"
        )
    return u_star, L, float(np.asarray(val)), decrement


def whitened_nodes(m: int, span: float, d: int):
    """Step 2: the tensor grid of ``m`` points per axis on ``[-span, span]^d`` (rows, in the
    whitened coordinates) and the mask of the nodes on its faces."""
    axis = np.linspace(-1.0, 1.0, m)
    z = np.stack(np.meshgrid(*([axis * span] * d), indexing="ij"), -1).reshape(-1, d)
    return z, np.any(np.abs(np.abs(z) - span) < 1e-12 * span, axis=1)


def grid_draws(rng, w: np.ndarray, z: np.ndarray, h: float, n_draws: int) -> np.ndarray:
    """Step 4: ``n_draws`` whitened points, a node with probability proportional to its
    weight ``w`` and a uniform offset within its cell of width ``h``."""
    idx = rng.choice(w.size, size=n_draws, p=w / float(w.sum()))
    return z[idx] + rng.uniform(-0.5 * h, 0.5 * h, size=(n_draws, z.shape[1]))


def log_mass(log_w: np.ndarray, h: float, L: np.ndarray) -> float:
    """``log(sum_nodes exp(log_w) h^d / det L)``: the integral of ``exp(log_w)`` over the
    grid, in the coordinates of ``U`` (the log evidence when ``log_w = -U``)."""
    top = float(np.max(log_w))
    return (top + float(np.log(np.sum(np.exp(log_w - top)))) + L.shape[0] * float(np.log(h))
            - float(np.sum(np.log(np.diag(L)))))


def grid_posterior(model, obs, kw, *, key, num_chains, num_samples, points=None, span=7.0,
                   max_doublings=2):
    """``(samples by chain, info)`` of ``model(obs, **kw)`` by grid quadrature (module docstring).

    ``samples``: every sample and deterministic site, shape ``(num_chains,
    num_samples, ...)``. ``info``: ``dims``, ``points``, ``span`` used,
    ``log_evidence``, ``mode`` (unconstrained), ``evaluations``. Raises
    ``ValueError`` for more than :data:`MAX_DIMS` latent dimensions, and
    :class:`GridError` when the mode has no positive curvature or the grid
    cannot be made wide enough. The nodes are evaluated in chunks of at most
    :data:`CHUNK_ELEMENTS` (node, likelihood term) pairs.
    """
    k_init, k_draw = jax.random.split(key)
    potential, postprocess, u_init = _potential(model, obs, kw, k_init)
    flat0, unravel = ravel_pytree(u_init)
    d = int(flat0.size)
    if d > MAX_DIMS:
        raise ValueError(
            f"method='grid' takes models with at most {MAX_DIMS} latent dimensions; this one has "
            f"{d} (sites {sorted(u_init)}); use 'nuts' or 'binned'"
        )
    m = int(points or DEFAULT_POINTS[d])

    def U(u):
        return potential(unravel(u))

    vg = jax.jit(jax.value_and_grad(U))
    u_star, L, u0, decrement = laplace(vg, flat0)
    Linv_T = np.linalg.inv(L.T)
    U_batch = jax.jit(jax.vmap(U))
    chunk = max(1, CHUNK_ELEMENTS // max(1, _terms(obs)))
    sp = float(span)
    for attempt in range(max_doublings + 1):
        z, on_face = whitened_nodes(m, sp, d)
        u = u_star[None, :] + z @ Linv_T.T
        Uz = _in_chunks(U_batch, u, chunk)
        Uz = np.where(np.isfinite(Uz), Uz, np.inf)
        lo = min(u0, float(Uz.min()))
        if float(Uz[on_face].min()) - lo >= FACE_DROP:
            break
        if attempt == max_doublings:
            raise GridError(
                f"method='grid': the posterior reaches the grid's faces at span {sp:g} sd of "
                "its Laplace approximation (a very skewed or multimodal posterior); use 'nuts'"
            )
        sp *= 2.0
    h = 2.0 * sp / (m - 1)
    log_ev = log_mass(-Uz, h, L)
    rng = np.random.default_rng(np.asarray(jax.random.key_data(k_draw)).ravel().astype(np.uint32))
    n_draws = num_chains * num_samples
    zd = grid_draws(rng, np.exp(-(Uz - lo)), z, h, n_draws)
    ud = u_star[None, :] + zd @ Linv_T.T
    post = jax.jit(jax.vmap(lambda v: postprocess(unravel(v))))(jnp.asarray(ud))
    samples = {k: np.asarray(v).reshape((num_chains, num_samples) + np.shape(v)[1:])
               for k, v in post.items()}
    info = {"dims": d, "points": m, "span": sp, "log_evidence": float(log_ev),
            "mode": [float(a) for a in u_star], "evaluations": int(Uz.size),
            "newton_decrement": decrement}
    return samples, info
