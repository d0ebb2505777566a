r"""Eq. (7) driven by the running gas: tagged particles kicked by the gas's own collisions.

Each of ``n_tagged`` tagged particles per gas obeys, between its collisions,
the Ornstein-Uhlenbeck equation of seed Eq. (7) in the gas's scaled frame,

.. math:: dw = -\gamma w\,dt + a(t)\,dW(t), \qquad \langle dW^2\rangle = dt,

with the amplitude :math:`a = |f\,v_{rel}|` held fixed between renewals, so
that :math:`1/\beta = a^2/(2\gamma)` is the variance the velocity relaxes to
(Eq. (8) with the noise normalised to :math:`\langle L L'\rangle = \delta`; the
seed's :math:`\langle L L'\rangle = 2\delta` gives :math:`1/\beta = a^2/\gamma`,
the same law up to a factor 2 in the scale of beta). The amplitude is renewed
at the tagged particle's own collision times, a Poisson process of rate
:math:`\lambda = 1` (the rate at which every gas particle collides), from a
partner drawn from the gas at that moment:

* ``variant="seed"``: :math:`v_{rel} = c_i - c_j`, a random pair ``i != j`` of
  the gas (the seed's reading: a known function of the gas);
* ``variant="self_consistent"``: :math:`v_{rel} = w - c_j`, the tagged
  particle's own velocity against a random gas particle ``j``.

``f`` is the gain of the scene's one channel (``scene.gains[0][0]``; the pure
gas: ``(1 + r)/2``). Between renewals the step is the exact OU step
(:class:`~superstat.langevin.integrators.ExactOU`), so the tagged process is
exact in law given the partners.

Units and frames. ``t`` counts collisions per particle; ``c`` and ``w`` are in
units of the gas's ``v0(t)`` (the scaled velocities of
:func:`superstat.collisions.simulate`), and ``gamma`` is the drift in that
scaled frame, where a tagged OU process with ``gamma > 0`` is stationary once
the gas is in its scaling state. A drift ``Gamma`` of the physical velocity
``v = v0 w`` maps to ``gamma = Gamma + d ln v0/dt``: the gas's cooling adds to
the drift (the pure gas: ``gamma = Gamma - (1 - r^2)/4``).

Granularity. The gas is advanced by its own scheme and loop (the compiled CPU
loop where :func:`superstat.collisions.simulate` picks it, else
:func:`superstat.collisions.driver.advance`), renormalised, in steps of ``dt``
(rounded to the scheme's grid); the tagged particles' renewals are at their
exact Poisson times, and a renewal inside ``(t_k, t_k + dt]`` takes its partner
from the gas state at ``t_k``. The tagged particles do not act on the gas. The
exact references (docs/theory.md §11) are derived and tested there.

Example::

    run = coupled(jax.random.key(0), PureGas(r=0.5), n_particles=2048, n_tagged=512,
                  gamma=1.0, t=20.0, n_saves=10, n_ensembles=4)
    print(run.table())
"""

from __future__ import annotations

import dataclasses
import math
import os

import jax
import jax.numpy as jnp
import numpy as np

from superstat._precision import resolve_dtype
from superstat._validation import (
    check_array,
    check_choice,
    check_int,
    check_key,
    check_memory,
    check_range,
    values_of,
)
from superstat.langevin.integrators import ExactOU

__all__ = ["coupled", "CoupledRun", "VARIANTS", "STARTS"]

VARIANTS = ("seed", "self_consistent")
STARTS = ("stationary", "zero")


def _number(name, value, lo, hi=None, **kw):
    """A number (a one-element list or array is one) in the interval, as a float."""
    vals = values_of(name, value)
    if vals.size != 1:
        raise ValueError(f"{name} must be one number, got {vals.size} values")
    return check_range(name, float(vals[0]), lo, hi, **kw)


def _one_species_gain(scene):
    """The gain ``f`` of a scene with one colliding species and no passive one."""
    from superstat.collisions.rules import rules_for

    rules_for(scene)  # a known scene, or the package's ValueError
    species = tuple(getattr(scene, "species", ()))
    if len(species) != 1 or any(scene.is_passive()):
        raise ValueError(
            f"scene must have one colliding species (PureGas or a one-species scene of one's "
            f"own), got {type(scene).__name__} with species {species}"
        )
    g = np.asarray(scene.gains[0][0], np.float64)
    if g.size != 1:
        raise ValueError(f"scene must be one scene, not a sweep (its gain has {g.size} values)")
    return float(g.ravel()[0])


def _save_chunks(t, times, n_saves, dt):
    """Chunk indices of the save times (each time rounded to the grid of ``dt``)."""
    if times is not None and n_saves is not None:
        raise ValueError("give either times or n_saves, not both")
    if times is None:
        n = check_int("n_saves", 1 if n_saves is None else n_saves, 1, 100_000)
        times = t * np.arange(1, n + 1) / n
    else:
        times = np.atleast_1d(check_array("times", times, ndim=(0, 1)))
        if np.any(times < 0) or np.any(times > t) or np.any(np.diff(times) < 0):
            raise ValueError(f"times must be non-decreasing and in [0, t = {t:g}], got {times}")
    return np.rint(times / dt).astype(np.int64)


def _one_key(key):
    """``key`` as one typed PRNG key (raw ``uint32`` key data accepted), or ValueError."""
    check_key("key", key)
    if not jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.wrap_key_data(jnp.asarray(key, jnp.uint32))
    if key.shape != ():
        raise ValueError(f"key must be one PRNG key, got an array of keys of shape {key.shape}")
    return key


def _validate(key, scene, n_particles, n_tagged, gamma, t, variant, scheme, n_saves, times,
              n_ensembles, dt, start, dtype):
    key = _one_key(key)
    f = _one_species_gain(scene)
    n = check_int("n_particles", n_particles, 2, 2**26)
    m = check_int("n_tagged", n_tagged, 1, 2**26)
    e = check_int("n_ensembles", n_ensembles, 1, 4096)
    gamma = _number("gamma", gamma, 0.0, None, lo_open=True)
    t = _number("t", t, 0.0, 1e7, lo_open=True)
    dt = _number("dt", dt, 0.0, 10.0, lo_open=True)
    check_choice("variant", variant, VARIANTS)
    check_choice("start", start, STARTS)
    from superstat.collisions.config import make_config
    from superstat.collisions.schemes import as_scheme

    sch = as_scheme(scheme)
    cfg = make_config(scene, n_particles=n, method=sch.name, fraction=sch.fraction,
                      dtype=resolve_dtype(dtype), observe=("velocities",))
    du = max(1, int(round(dt * cfg.units_per_t)))
    dt_eff = du / cfg.units_per_t
    chunks = _save_chunks(t, times, n_saves, dt_eff)
    if (int(chunks[-1]) + 1) * du >= 2**31:
        raise ValueError(f"t * n_particles must be below {2**32:g} (int32 event counters), "
                         f"got t = {t:g} with n_particles = {n}")
    n_bytes = 8.0 * e * (3 * m * len(chunks) + 3 * m + 2 * n)
    check_memory(f"coupled(n_ensembles={e}, n_tagged={m}, saves={len(chunks)})", n_bytes,
                 "save fewer times or run fewer tagged particles")
    return key, f, n, m, e, gamma, cfg, du, dt_eff, chunks


def _renew(rng, w, a, t_next, t_end, c, f, variant):
    """Renew, in place, the amplitude of the particles whose next collision is by ``t_end``;
    returns the mask of those renewed. ``c``: (E, N) gas rows, ``w``, ``a``: (E, M)."""
    due = t_next <= t_end
    e_idx, m_idx = np.nonzero(due)
    n = c.shape[1]
    j = rng.integers(0, n, e_idx.size)
    if variant == "seed":
        v_rel = c[e_idx, (j + rng.integers(1, n, e_idx.size)) % n] - c[e_idx, j]
    else:
        v_rel = w[e_idx, m_idx] - c[e_idx, j]
    a[e_idx, m_idx] = f * np.abs(v_rel)
    t_next[e_idx, m_idx] += rng.exponential(1.0, e_idx.size)
    return due


def _tagged_chunk(rng, tag, c, t0, t1, f, gamma, variant):
    """Carry the tagged particles from ``t0`` to ``t1``: exact OU legs between their
    renewals (:class:`~superstat.langevin.integrators.ExactOU`), each renewal against
    the gas rows ``c``. ``tag = (w, a, t_next, count)`` is updated in place."""
    w, a, t_next, count = tag
    ou = ExactOU()
    now = np.full(w.shape, t0)
    while True:
        leg = np.minimum(t_next, t1) - now
        temp = a * a / (2 * gamma)
        w[...] = np.asarray(ou.step(w, temp, temp, 1.0, gamma, leg, rng.standard_normal(w.shape)))
        now += leg
        due = _renew(rng, w, a, t_next, t1, c, f, variant)
        count += due
        if not due.any():
            return tag


def _start(rng, c, f, gamma, *, variant, start, shape):
    """Tagged state at ``t = 0``: velocities, amplitudes from the gas rows ``c``, first
    renewal times, zero counts."""
    n = c.shape[1]
    w = np.zeros(shape)
    if start == "stationary":
        w = rng.standard_normal(shape) * math.sqrt(f * f * n / ((n - 1) * gamma))
    a = np.zeros(shape)
    _renew(rng, w, a, np.zeros(shape), 0.0, c, f, variant)
    return w, a, rng.exponential(1.0, shape), np.zeros(shape, np.int64)


def _stepper(key, scene, cfg, e):
    """The gas: ``(states, step_to)`` by the collision package's own loop (the compiled
    CPU loop where ``simulate`` would pick it, else JAX)."""
    from superstat.collisions._ensemble import init_ensemble
    from superstat.collisions._loop import host_states, jax_stepper, numba_stepper
    from superstat.collisions.schemes import choose_backend

    backend = choose_backend("auto", cfg.method)
    ens = init_ensemble(key, scene, cfg, e, jax_stream=backend != "numba")
    if backend == "numba":
        key_data = np.asarray(jax.random.key_data(ens.keys))
        return host_states(ens.states), numba_stepper(scene, cfg, key_data, e)
    return ens.states, jax_stepper(ens, cfg, cfg.units_per_block)


def coupled(key, scene, *, n_particles, n_tagged, gamma, t, variant="seed", scheme=None,
            n_saves=None, times=None, n_ensembles=1, dt=0.25, start="stationary",
            dtype="float64"):
    r"""Tagged particles driven by the running gas (module docstring); a :class:`CoupledRun`.

    Args:
      key: JAX PRNG key (the gases and the tagged particles are drawn from it).
      scene: a scene with one colliding species (:class:`~superstat.scenes.PureGas`,
        or a one-species scene of one's own); ``f = scene.gains[0][0]``.
      n_particles: gas particles per ensemble, in [2, 2^26].
      n_tagged: tagged particles per ensemble, in [1, 2^26].
      gamma: drift of the scaled velocity (units of the collision rate), > 0.
      t: end time (collisions per particle), in (0, 1e7].
      variant: ``"seed"`` (``v_rel = c_i - c_j``) or ``"self_consistent"``
        (``v_rel = w - c_j``).
      scheme: the gas's scheme (``Exact()``, the default, or ``Batch(...)``).
      n_saves: save at ``t k / n_saves``, ``k = 1..n_saves`` (default 1: at ``t``);
        or ``times``: save times in ``[0, t]``, non-decreasing. Both are rounded to
        the grid of ``dt`` (``CoupledRun.times`` holds the times reached).
      n_ensembles: independent gases, each with its own tagged particles, in [1, 4096].
      dt: the gas's step between tagged updates (the partner state's granularity),
        in (0, 10], rounded to the scheme's grid.
      start: the tagged velocities at ``t = 0``: ``"stationary"`` (Gaussian of
        variance ``<a^2>/(2 gamma) = f^2 N/((N - 1) gamma)``, the seed variant's
        exact stationary value) or ``"zero"``.
      dtype: the gas's ``"float64"`` (needs x64) or ``"float32"``; the tagged particles
        are NumPy float64 (their OU step runs in JAX's precision).

    Every argument is checked before anything is compiled.
    """
    key, f, n, m, e, gamma, cfg, du, dt_eff, chunks = _validate(
        key, scene, n_particles, n_tagged, gamma, t, variant, scheme, n_saves, times,
        n_ensembles, dt, start, dtype)
    kg, kt = jax.random.split(key)
    rng = np.random.default_rng(np.asarray(jax.random.key_data(kt), np.uint32).ravel())
    gas, step_to = _stepper(kg, scene, cfg, e)
    tag = _start(rng, np.asarray(gas.x[:, :n, 0], np.float64), f, gamma, variant=variant,
                 start=start, shape=(e, m))
    saved = []
    k = 0
    for k_save in chunks:
        while k < k_save:
            _tagged_chunk(rng, tag, np.asarray(gas.x[:, :n, 0], np.float64), k * dt_eff,
                          (k + 1) * dt_eff, f, gamma, variant)
            k += 1
            gas = step_to(gas, k * du)
        saved.append((tag[0].copy(), tag[1].copy(), tag[3].copy(),
                      np.asarray(gas.log_v0, np.float64)))
    w, a, count, log_v0 = (np.stack(z) for z in zip(*saved, strict=True))
    tr = (1, 0, 2)
    return CoupledRun(
        times=chunks * dt_eff, velocities=np.transpose(np.asarray(w, np.float64), tr),
        amplitudes=np.transpose(np.asarray(a, np.float64), tr),
        renewals=np.transpose(np.asarray(count), tr), log_v0=np.asarray(log_v0, np.float64).T,
        gamma=gamma, gain=f, variant=variant, scene=scene, n_particles=n, dt=dt_eff,
        scheme=cfg.method, start=start)


def kurtosis_law(gamma, k_a, lam=1.0):
    r"""Stationary kurtosis of the tagged velocity, :math:`(6\gamma K_a + 3\lambda)/(2\gamma +
    \lambda)` (docs/theory.md, time-scale separation), for amplitudes renewed i.i.d. at rate
    ``lam`` with :math:`K_a = \langle a^4\rangle/\langle a^2\rangle^2`."""
    return (6 * gamma * k_a + 3 * lam) / (2 * gamma + lam)


@dataclasses.dataclass(frozen=True)
class CoupledRun:
    """Result of :func:`coupled`. Arrays are NumPy, shaped (n_ensembles, n_times, n_tagged).

    times: (n_times,) save times reached (collisions per particle).
    velocities: tagged velocities ``w`` (units of ``v0(t)``).
    amplitudes: the current amplitude ``a = |f v_rel|`` at the save times (the amplitude
        path sampled there; ``1/beta = a^2/(2 gamma)``).
    renewals: renewals of each tagged particle since ``t = 0`` (Poisson, mean ``t``).
    log_v0: (n_ensembles, n_times) ``log v0(t)`` of each gas.
    gamma, gain (``f``), variant, scene, n_particles, dt (the gas step between tagged
    updates), scheme, start: the settings.
    """

    times: np.ndarray
    velocities: np.ndarray
    amplitudes: np.ndarray
    renewals: np.ndarray
    log_v0: np.ndarray
    gamma: float
    gain: float
    variant: str
    scene: object
    n_particles: int
    dt: float
    scheme: str
    start: str

    def rows(self) -> list:
        """One dict per save time: ``<w^2>``, ``<a^2>/(2 gamma)``, kurtosis ``kappa`` of w,
        ``K_a``, the kurtosis law at that ``K_a`` and renewals per unit time (pooled)."""
        out = []
        for s, t in enumerate(self.times):
            w, a = self.velocities[:, s], self.amplitudes[:, s]
            w2, a2 = float(np.mean(w * w)), float(np.mean(a * a))
            k_a = float(np.mean(a**4)) / a2**2 if a2 > 0 else math.nan
            out.append(dict(
                t=float(t), w2=w2, a2_over_2gamma=a2 / (2 * self.gamma),
                kappa=float(np.mean(w**4)) / w2**2 if w2 > 0 else math.nan, K_a=k_a,
                kappa_law=kurtosis_law(self.gamma, k_a),
                renewal_rate=float(np.mean(self.renewals[:, s])) / t if t > 0 else math.nan))
        return out

    def table(self) -> str:
        """The :meth:`rows` as a Markdown table."""
        head = ("| t | <w^2> | <a^2>/(2 gamma) | kappa | K_a | law (6 gamma K_a + 3)/(2 gamma "
                "+ 1) | renewals / t |\n|---|---|---|---|---|---|---|")
        lines = [head]
        for r in self.rows():
            lines.append("| {t:.4g} | {w2:.4g} | {a2_over_2gamma:.4g} | {kappa:.4g} | {K_a:.4g} "
                         "| {kappa_law:.4g} | {renewal_rate:.4g} |".format(**r))
        e, _, m = self.velocities.shape
        return (f"{self.variant} variant, gamma = {self.gamma:g}, f = {self.gain:g}, "
                f"{e} gas(es) x {self.n_particles} particles, {m} tagged each, "
                f"gas step dt = {self.dt:.4g}\n" + "\n".join(lines))

    def to_dict(self) -> dict:
        """Settings and :meth:`rows`, JSON-ready (no per-particle arrays)."""
        e, _, m = self.velocities.shape
        return dict(variant=self.variant, gamma=self.gamma, gain=self.gain,
                    scene=repr(self.scene), n_particles=self.n_particles, n_tagged=m,
                    n_ensembles=e, dt=self.dt, scheme=self.scheme, start=self.start,
                    rows=self.rows())

    def plot(self, outdir) -> list:
        """Two figures in ``outdir`` (created): ``coupled_density.png`` (density of the last
        saved ``w``, log scale, against the Gaussian of the same variance and the
        gamma -> infinity mixture over the saved amplitudes) and ``coupled_amplitude.png``
        (the amplitude of a few tagged particles at the save times). Returns the paths."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        os.makedirs(outdir, exist_ok=True)
        w = self.velocities[:, -1].ravel()
        a = self.amplitudes[:, -1].ravel()
        sd = float(np.sqrt(np.mean(w * w)))
        x = np.linspace(-6 * sd, 6 * sd, 241)
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.hist(w, bins=np.linspace(-6 * sd, 6 * sd, 61), density=True, alpha=0.5,
                color="0.5", label="tagged w")
        ax.plot(x, np.exp(-x**2 / (2 * sd**2)) / (sd * np.sqrt(2 * np.pi)), "k:",
                label="Gaussian, same variance")
        var = np.maximum(a[:4000] ** 2 / (2 * self.gamma), 1e-300)
        mix = np.mean(np.exp(-x[:, None]**2 / (2 * var)) / np.sqrt(2 * np.pi * var), axis=1)
        ax.plot(x, mix, "C3", label="gamma -> inf: mixture over a")
        ax.set_yscale("log")
        ax.set_xlabel("w (units of v0)")
        ax.set_ylabel("density")
        ax.set_title(f"{self.variant}, gamma = {self.gamma:g}, t = {self.times[-1]:.3g}")
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths = [os.path.join(outdir, "coupled_density.png")]
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(6, 4))
        for i in range(min(4, self.amplitudes.shape[2])):
            ax.step(self.times, self.amplitudes[0, :, i], where="post", lw=1)
        ax.set_xlabel("t (collisions per particle)")
        ax.set_ylabel("a = |f v_rel| at the save times")
        fig.tight_layout()
        paths.append(os.path.join(outdir, "coupled_amplitude.png"))
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
        return paths
