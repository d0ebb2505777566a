r"""Stationary values of the inferred quantities under the batch map, and the exact scheme's floor.

The planner evaluates the pseudo-true ``n`` and ``sigma``
(:mod:`superstat.planning.estimands`) on the mean-field path of the batch map
``G -> (1 - f) G(k/lambda) + f G(pk/lambda) G(qk/lambda)`` started from a
Gaussian. Two limits of that path matter:

* **Batch scheme** (fraction ``f``): the path converges to the scheme's own
  stationary law, whose pseudo-true values are the truth a calibrated interval
  of a batch run covers.
* **Exact scheme**: the continuous-time path (:mod:`superstat.planning.cf_ode`)
  tends to Eq. (2) itself (to 4e-8 in ``G`` at ``t = 10^4``, tested), so its
  limit is the pseudo-true values of Eq. (2)'s cf on the planner's grid
  (:func:`exact_floor`: the quadrature error of the functionals, a few 1e-4 at
  most, the same at every ``r``). The finite-time bias is measured from that
  limit, so the quadrature error (a property of the numerics, not of the gas)
  cancels.

Convergence. From a Gaussian start the path settles at a rate that falls
with ``1 - r^2`` (measured, ``f = 0.01``: ``n`` (velocities) within 1e-5 of
its limit by ``t = 400`` at ``r = 0.5`` and by ``t = 6400`` at ``r = 0.9``).
:func:`path_limit` doubles ``t`` from ``t0 = 200 / (1 - r^2)`` until every
value changes by less than ``tol`` over a doubling. At the default tail
fraction ``q = 0.1`` and ``f`` in ``{0.02, 0.01}`` the limits for
``r <= 0.95`` are read from a table computed that way (``_stationary_table``,
written by ``python -m superstat.planning.stationary``; a slow test recomputes
entries off the table's nodes); other settings (``r`` beyond the table up to
``r -> 1``, other ``f`` or ``q``) take the map's fixed point by Newton's
method (:func:`batch_fixed_point`, about ten seconds at any ``r``). The
table's ``'exact'`` column (the earlier Richardson path) is no longer read.

Time ``t`` counts collisions per particle.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from superstat.planning import estimands as es

__all__ = ["path_values", "path_limit", "batch_fixed_point", "stationary_values", "TABLE_F",
           "TABLE_Q", "TABLE_R_MAX"]

TABLE_F = (0.02, 0.01, "exact")
TABLE_Q = 0.1
TABLE_R_MAX = 0.95
_KEYS = ("n_velocities", "n_beta", "sigma_tail")


def path_values(r: float, f, t: float, q: float) -> dict:
    """Pseudo-true values on the mean-field path at time ``t`` (Gaussian start).

    ``f`` a fraction: the batch map's path; ``f = None``: the continuous-time
    path (:func:`superstat.planning.estimands.mean_field_cf`).
    """
    from superstat.planning import batch_path

    if f is None:
        _, G = es.mean_field_cf(float(r), float(t), "exact")
    else:
        G = batch_path.batch_cf_grid(float(r), float(f), max(1, int(round(t / f))))
    return _values_of(G, q)


def _values_of(G, q) -> dict:
    e = es._fits(es._K, G, float(q))
    return {"n_velocities": e.n_velocities, "n_beta": e.n_beta, "sigma_tail": e.sigma_tail}


@functools.lru_cache(maxsize=64)
def path_limit(r: float, f: float, q: float, tol: float = 1e-5, t_cap: float = 1.0e6) -> tuple:
    """``(values, t)``: the ``t -> inf`` limit of :func:`path_values` and where it was reached.

    Doubles ``t`` from ``200 / (1 - r^2)`` until each value moves by less than
    ``tol`` over one doubling; raises ``RuntimeError`` past ``t_cap``.
    """
    t = 200.0 / (1.0 - r * r)
    prev = path_values(r, f, t, q)
    while True:
        t *= 2.0
        if t > t_cap:
            raise RuntimeError(f"batch map at r={r}, f={f} not stationary by t={t_cap:g}")
        cur = path_values(r, f, t, q)
        if max(abs(cur[k] - prev[k]) for k in _KEYS) < tol:
            return cur, t
        prev = cur


@functools.lru_cache(maxsize=16)
def batch_fixed_point(r: float, f: float, *, balanced: bool = True, tol: float = 1e-13,
                      max_iter: int = 40):
    """The batch map's stationary law on the planner's grid, by Newton's method.

    Solves ``E = T(E)`` for the excess ``E`` (``G = exp(-k^2/2) + k^2 E``) of
    :func:`superstat.theory.batch_cf_step`, from Eq. (2)'s excess (the ``f -> 0``
    answer), with the map's Jacobian from JAX (``E(0) = 0`` is kept by the map,
    which removes the scale family ``G(ck)`` of fixed points, so ``I - T'`` is
    invertible). With ``balanced=False`` this is the limit of the iteration (the
    path of :func:`path_limit`, and the table) at a cost independent of ``r``:
    the iteration's slowest mode relaxes at a rate near ``f (1 - r^2)^2 / 8`` per
    step, about ``1e5 / f`` steps to converge at ``r = 0.99``.

    ``balanced`` (default): the grid map's error at Eq. (2) (its value there minus
    the exact map's, which is in closed form; about 3e-8, from the cubic
    interpolation) is removed, as for the continuous-time path
    (:mod:`superstat.planning.cf_ode`). The slow mode amplifies that error by
    about ``8 / (f (1 - r^2)^2)`` into the limit: at ``r = 0.97`` the unbalanced
    fixed point is off by 0.003, 0.012 and -0.006 in ``n`` (velocities), ``n``
    (beta) and ``sigma`` (against the same map on a grid of twice the points),
    the balanced one agrees with that finer grid within 3e-4, 2e-4 and 2e-3.
    Returns ``G`` (2001 points on ``[0, 40]``); raises ``RuntimeError`` if the
    residual is not below ``tol`` after ``max_iter`` steps.
    """
    import jax
    import jax.numpy as jnp

    from superstat.planning import batch_path, cf_ode
    from superstat.theory import batch_cf_step

    k = np.linspace(0.0, batch_path.K_MAX, batch_path.NUM)
    r, f = float(r), float(f)
    with jax.enable_x64(True):
        step = jax.jit(lambda E: batch_cf_step(E, batch_path.K_MAX, f, r))
        jac = jax.jit(jax.jacfwd(lambda E: batch_cf_step(E, batch_path.K_MAX, f, r)))
        E2 = cf_ode._eq2_excess(k)
        E = jnp.asarray(E2, jnp.float64)
        defect = np.zeros(k.size)
        if balanced:
            p = (1.0 - r) / 2.0
            lam = math.sqrt(1.0 - f * (1.0 - r * r) / 2.0)
            g2 = lambda x: (1.0 + np.abs(x)) * np.exp(-np.abs(x))  # noqa: E731 - Eq. (2)
            exact = (1.0 - f) * g2(k / lam) + f * g2(p * k / lam) * g2((1.0 - p) * k / lam)
            h = k[1] - k[0]
            inside = (k > 0) & (k / lam < batch_path.K_MAX - 2.0 * h)  # as the map's own mask
            ks = np.where(k > 0, k, 1.0)
            exact_e = np.where(inside, (exact - np.exp(-0.5 * k * k)) / (ks * ks), 0.0)
            defect = np.asarray(step(E)) - exact_e
        eye = np.eye(k.size)
        for _ in range(max_iter):
            res = np.asarray(step(E)) - defect - np.asarray(E)
            if np.max(np.abs(res)) < tol:
                break
            E = E + jnp.asarray(np.linalg.solve(eye - np.asarray(jac(E)), res))
        else:
            raise RuntimeError(f"batch map at r={r}, f={f}: Newton's method did not converge "
                               f"(residual {np.max(np.abs(res)):.2g})")
        E = np.asarray(E, dtype=float)
    return np.exp(-0.5 * k * k) + k * k * E


@functools.lru_cache(maxsize=1)
def _table():
    from superstat.planning import _stationary_table as tab

    return np.asarray(tab.R), {f: np.asarray(tab.VALUES[f]) for f in TABLE_F}


def _from_table(r: float, f: float):
    from scipy.interpolate import CubicSpline

    rs, vals = _table()
    v = vals[f]
    return {k: float(CubicSpline(rs, v[:, j])(r)) for j, k in enumerate(_KEYS)}


def stationary_values(r, f, q=0.1) -> dict:
    """Limit of the pseudo-true values on the path: the table where available, else the
    values of the map's fixed point (:func:`batch_fixed_point`, the same limit as
    :func:`path_limit`, within 1e-7 of the table at r = 0.5, 0.9, 0.95).

    ``f``: the batch fraction, or ``None`` for the continuous-time scheme (whose limit is
    Eq. (2) at every r).
    """
    r, q = float(r), float(q)
    if f is None:
        return _eq2_values(q)
    f = float(f)
    if q == TABLE_Q and f in TABLE_F and r <= TABLE_R_MAX:
        return _from_table(r, f)
    return _values_of(batch_fixed_point(r, f), q)


@functools.lru_cache(maxsize=16)
def _eq2_values(q: float) -> dict:
    k, G = es.scaling_cf_grid()
    return _values_of(G, q)


def exact_floor(r, q=0.1) -> dict:
    """Pseudo-true values of Eq. (2)'s cf on the planner's grid minus ``(3, 3, 2)``.

    The limit of the continuous-time path is Eq. (2) (``tests/planning/test_cf_ode.py``),
    so this is the quadrature error of the functionals, the same at every ``r``.
    """
    a = _eq2_values(float(q))
    exact = {"n_velocities": 3.0, "n_beta": 3.0, "sigma_tail": 2.0}
    return {k: a[k] - exact[k] for k in _KEYS}


def _write_table(path: str, rs) -> None:
    import jax

    rows = {f: [] for f in TABLE_F}
    with jax.enable_x64(True):
        for r in rs:
            for f in TABLE_F:
                v, t = path_limit(float(r), f, TABLE_Q)
                rows[f].append([v[k] for k in _KEYS])
                print(f"r = {r:.2f}, f = {f}: {[round(v[k], 6) for k in _KEYS]} "
                      f"(stationary by t = {t:g})",
                      flush=True)
    lines = [
        '"""Stationary pseudo-true values of the batch map (see superstat.planning.stationary).',
        "",
        "Written by ``python -m superstat.planning.stationary``; do not edit. Rows: r;",
        "columns: n (velocities), n (beta), sigma (tail, q = 0.1), from a Gaussian start",
        "iterated until each value moved by less than 1e-5 over a doubling of t; keys: the",
        "batch fraction, or 'exact' (Richardson's cf from f = 0.02 and 0.01).",
        '"""',
        "",
        f"R = {[round(float(r), 6) for r in rs]!r}",
        "VALUES = {",
    ]
    for f in TABLE_F:
        lines.append(f"    {f!r}: [")
        lines += [f"        [{', '.join(f'{x:.8f}' for x in row)}]," for row in rows[f]]
        lines.append("    ],")
    lines.append("}")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":  # pragma: no cover - table writer
    import os

    here = os.path.dirname(os.path.abspath(__file__))
    grid = [round(0.05 * i, 2) for i in range(19)] + [0.925, 0.95]
    _write_table(os.path.join(here, "_stationary_table.py"), grid)
