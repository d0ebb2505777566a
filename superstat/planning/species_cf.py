r"""Mean-field law of each species of a mixture or impurity scene at time t.

The Boltzmann equations of the scenes (docs/theory.md §3.3, §4.2) in terms of
the characteristic functions ``F_a(k, t)`` of the physical velocities,

.. math:: \partial_t F_a(k) = -F_a(k) + \sum_b w_{ab} F_a((1 - g_{ab}) k) F_b(g_{ab} k),

with ``w_ab`` the probability that a collision of an ``a`` particle is with a
``b`` particle and ``g_ab`` its gain, both from the scene's own
:meth:`~superstat.scenes.SceneModel.channels` (``x_b`` in a mixture; for an
impurity (``a = imp``) always the fluid, ``g = 1 - Q``; the fluid only meets
itself, ``g = (1 + r)/2``); the start has ``<v_a^2> = 1/m_a``
(:func:`superstat.scenes.initial_variances`). ``t``
counts collisions per particle. Each species is carried in its own scaled
variable ``kappa = k sqrt(<v_a^2>)`` (unit variance), as the excess over the
Gaussian, ``G_a = exp(-kappa^2/2) + kappa^2 E_a``, on the planner's grid
``kappa in [0, 40]`` (2001 points). The continuous-time (exact scheme) law is
integrated by an implicit adaptive solver with the variances in closed form
(:mod:`superstat.planning.cf_ode`; cost growing like ``log t``). The batch
scheme's law is its own discrete map of step ``h = f`` (each particle collides
with probability ``h``), whose variances follow the exact recursion
``<v_a^2>' = (1 - h)<v_a^2> + h sum_b w_ab [(1 - g_ab)^2 <v_a^2> + g_ab^2 <v_b^2>]``.

Since velocities are Gaussian given their collision history (docs/theory.md
§2.7, which holds species by species), ``G_a(k) = E exp(-k^2 S_a/2)`` is also
the Laplace transform of the conditional variance ``S_a``: the pseudo-true
values of :mod:`superstat.planning.estimands` apply to each species
unchanged. Start: Gaussian velocities (``init_state="gaussian"``).
"""

from __future__ import annotations

import functools

import numpy as np

from superstat._validation import check_choice, check_positive, check_range
from superstat.collisions.schemes import is_discrete
from superstat.planning import cf_ode
from superstat.scenes import Channels, initial_variances

__all__ = ["Channels", "channels", "species_cf", "K_MAX", "NUM"]

K_MAX = 40.0
NUM = 2001


def channels(scene) -> Channels:
    """The collision channels of a scene: its own :meth:`~superstat.scenes.SceneModel.channels`."""
    if not hasattr(scene, "channels"):
        raise TypeError(f"no species channels for a {type(scene).__name__} scene: a scene "
                        "provides channels() (superstat.scenes.SceneModel, docs/scenes.md)")
    return scene.channels()


@functools.lru_cache(maxsize=8)
def _stepper(n_species: int, num: int = NUM):
    import jax
    import jax.numpy as jnp

    from superstat.theory._special import interp_uniform_cubic

    dk = K_MAX / (num - 1)
    k = jnp.arange(num) * dk

    def G_of(E, x):
        x = jnp.abs(x)  # G is even; 1 - g_ab < 0 for a heavy partner (g_ab > 1) or Q < 0
        Ep = jnp.concatenate([E[1:2], E, jnp.zeros(2, E.dtype)])
        return jnp.exp(-0.5 * x * x) + x * x * interp_uniform_cubic(x, -dk, dk, Ep, right=0.0)

    def step(carry, w, g, h):
        E, var = carry  # E: (A, NUM) excess per species, var: (A,) physical variances
        new_var = (1.0 - h) * var + h * jnp.sum(
            w * ((1.0 - g) ** 2 * var[:, None] + g**2 * var[None, :]), axis=1
        )
        sd, sd_new = jnp.sqrt(var), jnp.sqrt(new_var)
        rows = []
        for a in range(n_species):
            x = k * sd[a] / sd_new[a]  # own argument, in a's old scaled units
            Gn = (1.0 - h) * G_of(E[a], x)
            for b in range(n_species):
                xb = k * g[a, b] * sd[b] / sd_new[a]
                Gn = Gn + h * w[a, b] * G_of(E[a], (1.0 - g[a, b]) * x) * G_of(E[b], xb)
            ks = jnp.where(k > 0, k, 1.0)
            inside = (k > 0) & (x < K_MAX - 2.0 * dk)
            rows.append(jnp.where(inside, (Gn - jnp.exp(-0.5 * k * k)) / (ks * ks), 0.0))
        new_var = new_var / jnp.max(new_var)  # the scale is arbitrary: keep it O(1)
        return jnp.stack(rows), new_var

    @jax.jit
    def run(E, var, w, g, h, n):
        return jax.lax.fori_loop(0, n, lambda _, c: step(c, w, g, h), (E, var))

    return run


_PATHS: dict = {}


def _path(ch: Channels, h: float, steps: int, var0: tuple, num: int = NUM):
    """State after ``steps`` steps of size ``h``, continuing from the latest cached state
    (``num`` grid points on ``[0, K_MAX]``)."""
    import jax
    import jax.numpy as jnp

    A = len(ch.names)
    with jax.enable_x64(True):
        path = _PATHS.setdefault((ch, h, var0, num), {})
        if steps not in path:
            done = [s for s in path if s <= steps]
            if done:
                start = max(done)
                E, var = path[start]
            else:
                start = 0
                E, var = jnp.zeros((A, num), jnp.float64), jnp.asarray(var0, jnp.float64)
            w = jnp.asarray(ch.weight, jnp.float64)
            g = jnp.asarray(ch.g, jnp.float64)
            path[steps] = _stepper(A, num)(E, var, w, g, float(h), int(steps - start))
        E, var = path[steps]
        return np.asarray(E, dtype=float), np.asarray(var, dtype=float)


@functools.lru_cache(maxsize=256)
def _species_cf_cached(ch: Channels, t: float, var0: tuple, method: str, fraction: float,
                       step: float):
    k = np.linspace(0.0, K_MAX, NUM)
    if cf_ode.uses_discrete_map(method):
        e, v = _path(ch, fraction, max(1, int(round(t / fraction))), var0)
        G = np.exp(-0.5 * k * k)[None, :] + (k * k)[None, :] * e
        return k, G, v / v[0]
    G, v = cf_ode.law(ch.weight, ch.g, var0, t, step=step)
    return k, G, v


def species_cf(scene, t: float, *, method: str = "exact", fraction: float = 0.02,
               step: float = cf_ode.STEP):
    """Mean-field cf of each species' unit-variance velocity at time ``t``, Gaussian start.

    ``method="exact"``: the continuous-time law (:mod:`superstat.planning.cf_ode`);
    ``"batch"``: the batch scheme's own map with step ``fraction`` (a fraction
    ``f`` of the particles collides per step, ``t = steps f``).

    Returns ``(k, G, var)``: the grid (``[0, 40]``, 2001 points), ``G`` of shape
    ``(species, 2001)`` (order: species 1, 2 of a mixture; fluid, impurity of an
    impurity scene), and the variances ``<v_a^2>`` relative to the first
    species'. The initial variances are ``1/m_a`` (``T0 = 1``), as in
    :func:`superstat.collisions.simulate`. Cached; exact scheme: one
    integration per scene serves every time; batch scheme: a later time
    continues from the latest earlier one computed. ``step``: the exact
    scheme's solver grid, every ``step``-th node of the planner's grid
    (:func:`superstat.planning.cf_ode.solve`; ignored by the batch map).

    Example::

        >>> from superstat.scenes import Mixture
        >>> k, G, var = species_cf(Mixture(1.0, 1.0, 0.5, 0.5, 0.5, 0.5), 20.0)
        >>> G.shape, round(float(var[1]), 6)
        ((2, 2001), 1.0)
    """
    t = check_positive("t", t)
    check_choice("method", method, ("exact", "batch"))
    fraction = check_range("fraction", fraction, 0.0, 1.0, lo_open=True)
    ch = channels(scene)
    check = getattr(scene, "check_mean_field", None)
    if check is not None:  # e.g. an impurity needs |Q| < Q_c
        check()
    var0 = initial_variances(scene)
    m = max(var0)
    return _species_cf_cached(
        ch,
        float(t),
        tuple(v / m for v in var0),
        method,
        float(fraction) if is_discrete(method) else 0.0,
        float(step) if not is_discrete(method) else 0.0,
    )
