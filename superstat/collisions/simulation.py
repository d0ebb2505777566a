"""``simulate``: run ensembles of a scene and collect the requested observables.

Time ``t`` counts collisions per particle (every particle collides at Poisson
rate 1). Velocities are returned scaled, ``c = v / v0(t)`` with
``v0(t)^2 = T(t)/T0`` and ``T = (1/N) sum_i m_i v_i^2`` the fluid temperature
(for a mixture: both species together, so ``mean(m c^2) = 1`` over all
particles; impurities are not counted), and ``T0`` the sample's initial
temperature. To rescale species a by its own temperature use
``c * sqrt(m_a / exp(log_temperature[..., a] - 2 log_v0))``.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import warnings

import jax
import numpy as np

from superstat._validation import (
    check_array,
    check_choice,
    check_int,
    check_key,
    check_memory,
    check_positive,
)
from superstat.collisions import _checkpoint
from superstat.collisions._ensemble import (
    init_ensemble,
    make_observer,
    member_keys,
    place,
    resolve_sharding,
    scene_axis,
)
from superstat.collisions._loop import host_states, jax_stepper, numba_stepper, run_loop
from superstat.collisions._schedule import stop_schedule
from superstat.collisions.config import (
    DEFAULT_FRACTION,
    OBSERVABLES,
    CollisionConfig,
    make_config,
)
from superstat.collisions.rules import rules_for
from superstat.collisions.schemes import choose_backend
from superstat.scenes import check_scene, check_scene_dtype, sweep_of

__all__ = ["GasRun", "simulate", "DEFAULT_FRACTION"]


@dataclasses.dataclass(frozen=True)
class GasRun:
    """Result of :func:`simulate`. Arrays are NumPy; ``None`` where not observed.

    times: (n_times,) the times reached (requested times rounded to the
        scheme's grid: ``dt = 2K/N`` per batch step, ``1/(N/2 + n_imp)`` per event).
    velocities, S: (n_ensembles, n_times, N) scaled velocities and conditional
        variances (units of ``v0(t)`` and ``v0(t)^2 exp(log_S_scale)``).
    log_S_scale: (n_ensembles, n_times) with ``S``: 0 at ordinary settings; in a
        long run at small N (the mean-field S outgrows the sample temperature,
        docs/theory.md §2.7) a multiple of ``log 2`` that keeps S in range, so S
        in units of ``v0(t)^2`` is ``S * exp(log_S_scale)`` (impurity_S alike).
    log_v0: (n_ensembles, n_times).
    log_temperature, temperature: (n_ensembles, n_times) for the pure gas,
        (n_ensembles, n_times, 2) per species for a mixture (species 1, 2) and
        for the impurity scene (fluid, impurities), (n_ensembles, n_times, S)
        for a scene of one's own (its species in order, a passive one
        included); in units of ``T0``.
        ``temperature`` may underflow to 0 in long runs; ``log_temperature``
        does not.
    species: (N,) int8 (1 or 2) for a mixture, ``1 .. S`` (species order) for a scene
        of one's own, else None.
    impurity_velocities, impurity_S: (n_ensembles, n_times, n_impurities): the
        impurities, or the passive species of a scene of one's own.
    collision_counts: (n_ensembles, n_times, N + n_impurities) collisions per
        particle so far.
    ecf: (n_ensembles, n_times, n_k) ``mean_i cos(k c_i)`` at ``ecf_k``.
    histogram: (n_ensembles, n_times, n_bins) counts of c in ``hist_edges``.
    backend: the backend that ran, ``"jax"`` or ``"numba"``; backend_reason:
        why (the rule of ``backend="auto"``, or the option that needed JAX).
    """

    times: np.ndarray
    log_v0: np.ndarray
    scene: object
    method: str
    fraction: float
    n_particles: int
    n_impurities: int
    dtype: str
    config: CollisionConfig
    velocities: np.ndarray | None = None
    S: np.ndarray | None = None
    log_temperature: np.ndarray | None = None
    species: np.ndarray | None = None
    impurity_velocities: np.ndarray | None = None
    impurity_S: np.ndarray | None = None
    log_S_scale: np.ndarray | None = None
    collision_counts: np.ndarray | None = None
    ecf: np.ndarray | None = None
    ecf_k: np.ndarray | None = None
    histogram: np.ndarray | None = None
    hist_edges: np.ndarray | None = None
    backend: str = "jax"
    backend_reason: str = ""

    @property
    def scheme(self):
        """The collision scheme of the run, :class:`~superstat.collisions.schemes.Exact` or
        :class:`~superstat.collisions.schemes.Batch`."""
        from superstat.collisions.schemes import SCHEMES

        cls = SCHEMES[self.method]
        return cls(self.fraction) if cls.discrete else cls()

    @property
    def beta(self):
        """Beck's fluctuating inverse temperature ``1/S`` (units of
        ``exp(-log_S_scale) / v0^2``)."""
        return None if self.S is None else 1.0 / self.S

    @property
    def temperature(self):
        """``T/T0`` (may underflow to 0; see ``log_temperature``)."""
        return None if self.log_temperature is None else np.exp(self.log_temperature)


def _save(path, states, keys_data, done, obs, fp):
    _checkpoint.save(path, states, keys_data, done, obs, fp)


def _load(path, states_like, obs_like, fp, *, units, stops, big):
    return _checkpoint.load(path, states_like, obs_like, fp, units=units, stops=stops, big=big)


def _check_checkpoint_path(checkpoint):
    """The checkpoint's folder exists and is writable (checked before any work)."""
    if isinstance(checkpoint, bytes) or not isinstance(checkpoint, (str, os.PathLike)):
        raise ValueError(f"checkpoint must be a file path (a str or os.PathLike), got "
                         f"{checkpoint!r}")
    path = os.fspath(checkpoint)
    if not isinstance(path, str) or not path:
        raise ValueError(f"checkpoint must be a file path, got {checkpoint!r}")
    if os.path.isdir(path):
        raise ValueError(f"checkpoint {path!r} is a folder; give a file path such as run.npz")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"checkpoint {path!r}: its folder {folder!r} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".probe")
        os.close(fd)
        os.remove(tmp)
    except OSError as exc:
        raise ValueError(
            f"checkpoint {path!r}: its folder {folder!r} is not writable ({exc.strerror})"
        ) from None
    return path


def _resolve_backend(backend, cfg):
    """``(backend, reason)``: ``"jax"`` or ``"numba"`` from the user's choice, and why
    (see :func:`simulate`)."""
    check_choice("backend", backend, ("jax", "numba", "auto"))
    from superstat.collisions import numba_exact

    if backend == "auto":
        chosen = choose_backend(backend, cfg.method)
        if chosen == "numba":
            return chosen, "backend='auto': the compiled CPU loop (numba installed, JAX on the CPU)"
        why = ("numba is not installed" if not numba_exact.available()
               else f"JAX's default device is {jax.default_backend()!r}, not the CPU")
        return chosen, f"backend='auto': JAX, since {why}"
    if backend == "numba":
        if not numba_exact.available():
            raise ValueError("backend='numba' needs numba (pip install numba); use backend='jax'")
    return backend, f"backend={backend!r} given"


def _numba_or_fallback(backend, reason, requested, scene, cfg, n_e, sharding):
    """``(backend, reason)`` once the scene and ``sharding`` are known: the compiled
    loops take scenes of at most 3 species and run on the host, so under
    ``backend="auto"`` a larger scene or a given ``jax.sharding.Sharding`` runs on
    JAX (the reason says which); under ``backend="numba"`` the scene is refused."""
    if backend != "numba":
        return backend, reason
    from superstat.collisions.numba_exact import coefficient_tables

    if requested == "auto" and sharding not in ("auto", None):
        return "jax", "backend='auto': JAX, since a sharding was given (numba runs on the host)"
    try:
        coefficient_tables(scene, cfg, n_e)
    except ValueError as exc:
        if requested != "auto":
            raise
        return "jax", f"backend='auto': JAX, since the compiled loop cannot run it ({exc})"
    return backend, reason


def _check_inputs(cfg, key, names, *, n_ensembles, init_state, backend, times, ecf_k,
                  hist_edges, checkpoint, checkpoint_every, resume):
    """Validate :func:`simulate`'s arguments before any work.

    Returns ``(n_ensembles, (backend, reason), times, ecf_k, hist_edges, checkpoint)``
    as checked arrays, the resolved backend with why, and the checkpoint path.
    """
    check_key("key", key)
    n_e = check_int("n_ensembles", n_ensembles, 1, 2**31 - 1)
    check_choice("init_state", init_state, ("gaussian",))
    backend = _resolve_backend(backend, cfg)
    t_arr = check_array("times", times, ndim=1)
    if np.any(t_arr < 0):
        raise ValueError("times must be non-negative")
    if np.any(np.diff(t_arr) < 0):
        raise ValueError("times must be sorted in increasing order")
    if "ecf" in names:
        if ecf_k is None:
            raise ValueError("ecf_k must be given when observing 'ecf'")
        ecf_k = check_array("ecf_k", ecf_k, ndim=1)
    if "histogram" in names:
        if hist_edges is None:
            raise ValueError("hist_edges must be given when observing 'histogram'")
        hist_edges = check_array("hist_edges", hist_edges, ndim=1, min_size=2)
        if np.any(np.diff(hist_edges) <= 0):
            raise ValueError("hist_edges must be strictly increasing")
    check_positive("checkpoint_every", checkpoint_every)
    if not isinstance(resume, (bool, np.bool_)):
        raise ValueError(f"resume must be True or False, got {resume!r}")
    if checkpoint is not None:
        checkpoint = _check_checkpoint_path(checkpoint)
    return n_e, backend, t_arr, ecf_k, hist_edges, checkpoint


def _check_size(cfg, n_e, n_times, names, ecf_k, hist_edges):
    """Refuse a run whose states and snapshots would not fit in memory."""
    per_obs = {"velocities": cfg.n_rows, "S": cfg.n_rows, "temperature": 2, "counts": cfg.n_rows,
               "ecf": 0 if ecf_k is None else np.size(ecf_k),
               "histogram": 0 if hist_edges is None else np.size(hist_edges)}
    check_memory(
        f"n_ensembles={n_e} x n_particles={cfg.n_rows} with {n_times} observation times",
        np.dtype(cfg.dtype).itemsize * n_e
        * (4.0 * cfg.n_rows * (cfg.n_cols + 2)
           + n_times * (1 + sum(per_obs[n] for n in set(names)))),
        "reduce n_particles, n_ensembles, the number of times or what is observed",
    )


def _resume(checkpoint, ens, observer, fp, sched, sharding):
    """``(states, done, obs)``: from ``checkpoint`` when it exists, else the initial ones."""
    if checkpoint is None:
        return ens.states, 0, {}
    if not os.path.exists(checkpoint):
        warnings.warn(
            f"resume=True but checkpoint {checkpoint!r} does not exist: starting from t = 0",
            UserWarning,
            stacklevel=3,
        )
        return ens.states, 0, {}
    obs_like = jax.eval_shape(observer, ens.states, ens.scene)
    states, done, obs = _load(checkpoint, ens.states, obs_like, fp, units=sched.units,
                              stops=sched.stops, big=sched.big)
    if sharding is not None:
        states = place(states, sharding)
    return states, done, obs


def _assemble(obs, sched, cfg, scene, axis, *, method, backend, ecf_k, hist_edges,
              backend_reason="") -> GasRun:
    """The :class:`GasRun` of the snapshots ``obs`` (name -> list over times of (members, ...))."""

    def stacked(name):
        if name not in obs:
            return None
        return np.moveaxis(np.stack(obs[name]), 0, 1)

    species = rules_for(scene).species(scene, cfg) if axis is None else None
    fields = ("log_v0", "velocities", "S", "log_temperature", "impurity_velocities",
              "impurity_S", "log_S_scale", "collision_counts", "ecf", "histogram")
    return GasRun(
        times=np.array([u / sched.per_t for u in sched.units]),
        scene=scene,
        method=method,
        fraction=cfg.fraction,
        n_particles=cfg.n_particles,
        n_impurities=cfg.n_impurities,
        dtype=cfg.dtype,
        config=cfg,
        species=species,
        ecf_k=None if ecf_k is None else np.asarray(ecf_k),
        hist_edges=None if hist_edges is None else np.asarray(hist_edges),
        backend=backend,
        backend_reason=backend_reason,
        **{name: stacked(name) for name in fields},
    )


def _scheme_arguments(scheme, method, fraction):
    """``(method, fraction)`` for the lower layers from a scheme object or a method name.

    Both routes are one rule (:func:`~superstat.collisions.schemes.as_scheme`): a
    fraction with the exact scheme is refused, and the batch scheme's default
    fraction (``Batch()``, or ``method="batch"`` without one) is passed on as
    ``None``, which :func:`~superstat.collisions.config.make_config` raises to
    ``2/N`` (one pair per step) for small ``N``.
    """
    from superstat.collisions.schemes import SCHEMES, as_scheme

    if scheme is not None and method is not None:
        raise ValueError(f"give scheme= or method=, not both (scheme={scheme!r}, "
                         f"method={method!r})")
    if method is not None:
        check_choice("method", method, tuple(sorted(SCHEMES)))
    s = as_scheme(scheme if method is None else method, fraction=fraction)
    if s.discrete and s.fraction == DEFAULT_FRACTION:
        return s.name, None
    return s.name, s.fraction


def simulate(
    key,
    scene,
    *,
    n_particles: int,
    times,
    n_ensembles: int = 1,
    scheme=None,
    method: str | None = None,
    fraction: float | None = None,
    n_impurities: int = 0,
    dtype="float64",
    observe=("velocities", "S", "temperature"),
    init_state: str = "gaussian",
    ecf_k=None,
    hist_edges=None,
    progress: bool = False,
    checkpoint: str | os.PathLike | None = None,
    checkpoint_every: float = 10.0,
    resume: bool = False,
    sharding="auto",
    backend: str = "auto",
    processes: str = "auto",
) -> GasRun:
    """Simulate ``n_ensembles`` independent gases of ``n_particles`` (seed Eq. (1)).

    Args:
      key: a JAX PRNG key (``jax.random.key(seed)``, or raw ``uint32`` key
        data); member e uses ``split(key, n_ensembles)[e]``. An array of
        ``n_ensembles`` keys gives the member keys directly (so
        ``simulate(keys[e:e+1], ..., n_ensembles=1)`` reruns member e alone).
        Reproducibility, exactly: (1) the same call (key, settings,
        ``n_ensembles``, dtype, on the same backend and JAX version) gives
        bit-identical results, also when it is interrupted and resumed from a
        checkpoint, and with or without ``progress``; (2) member e alone and
        member e among others draw the same random stream: the same pairs
        collide at the same steps, so ``collision_counts`` are identical, and
        every floating-point output agrees to rounding, within
        ``64 * eps * max(|x|, 1)`` elementwise (``eps`` of the dtype; tested at
        t <= 20). Not to the last bit: XLA (on CPU it always allows fused
        multiply-adds) may contract ``a*b + c`` differently for another batch
        shape, which changes the last bit of some conditional variances S.
      scene: :class:`~superstat.scenes.PureGas`, ``Mixture`` or ``Impurity``, or a
        scene of one's own (a :class:`~superstat.scenes.SceneModel`,
        docs/scenes.md); fields may be 1-D arrays of length ``n_ensembles`` (a
        parameter sweep).
        A ``Mixture`` must leave both species non-empty, ``1 <= round(p N) <=
        N - 1`` (else ``ValueError``: an empty species has no temperature).
      times: sorted non-negative times (t = collisions per particle) at which
        to observe.
      scheme: the collision scheme, :class:`~superstat.collisions.schemes.Exact`
        (the continuous-time process, exactly) or
        :class:`~superstat.collisions.schemes.Batch` (a fraction ``f`` of the
        particles per step; the seed's scheme); give it or ``method``, not both.
        Neither given: :data:`~superstat.collisions.schemes.DEFAULT_SCHEME`
        (``Exact()``, the default of :func:`superstat.plan` and
        :func:`superstat.beck_test` too).
      method: the scheme by its short name, ``"exact"`` or ``"batch"`` (with
        ``fraction``).
      fraction: ``f`` in (0, 1] for the batch scheme; ``None`` means
        ``DEFAULT_FRACTION`` (0.02; at least one pair per step), whose bias is
        below the noise of a 2.6e5-particle run (benchmarks/collisions.md).
        One rule on both routes: the default fraction (``method="batch"``
        without one, or ``Batch()``, equal to ``Batch(0.02)``) is raised to
        ``2/N`` where it would pair nobody (``N < 100``, ``GasRun.fraction``
        records it); any other fraction below ``2/N`` is refused, and a
        fraction with the exact scheme too.
      n_impurities: test particles of an ``Impurity`` scene, or of the passive
        species of a scene of one's own (>= 1 there; 0 for any other scene).
      dtype: ``"float64"`` (needs JAX 64-bit mode) or ``"float32"``.
      observe: any of ``"velocities"``, ``"S"``, ``"temperature"``, ``"counts"``,
        ``"ecf"`` (needs ``ecf_k``), ``"histogram"`` (needs ``hist_edges``).
      init_state: ``"gaussian"`` (the only initial law for which S is exact).
      progress: show a tqdm bar over stops.
      checkpoint: a ``.npz`` path (its folder must exist and be writable; this
        is checked before the run) written every ``checkpoint_every`` units of t
        (rounded to a whole number, at least 1) and at the end; with
        ``resume=True`` a run restarts from it and gives bit-identical results
        to an uninterrupted run (the renormalisation points do not depend on
        where a run stops). The file also holds the snapshots taken so far and
        a checksum; a damaged, foreign or edited file, or one from other
        settings (the differing setting is named), raises ``ValueError``; with
        ``resume=True`` and no file a ``UserWarning`` says the run starts at 0.
      sharding: ``"auto"`` places the ensemble axis over ``jax.devices()``
        when it divides evenly; ``None`` or a ``jax.sharding.Sharding``.
      backend: ``"auto"`` (default), ``"jax"`` (any device) or ``"numba"``: a
        compiled loop on the host CPU, members in parallel over the cores, each
        member sequential (:mod:`superstat.collisions.numba_exact` for the exact
        scheme, :mod:`superstat.collisions.numba_batch` for the batch scheme;
        needs numba). The same process, exactly, but its own random stream:
        seeded results differ from the JAX backend's (equal in law). ``"auto"``
        picks ``"numba"`` for both schemes when numba is installed and JAX's
        default backend is the CPU (several times faster per collision there,
        benchmarks/collisions.md), else ``"jax"`` (an accelerator); it runs JAX
        where an option needs it, a scene of more than 3 species or a given
        ``jax.sharding.Sharding``. ``GasRun.backend`` says which ran and
        ``GasRun.backend_reason`` why. ``sharding`` does not apply to the numba
        backend. A checkpoint resumes only on the backend that wrote it (the
        streams differ; another backend's file is refused, naming the setting).
      processes: ``"auto"``: in a ``jax.distributed`` job of several
        processes, each runs its share of the members and every process
        returns the whole run, member results as in a one-process run
        (:mod:`superstat.collisions.multiprocess`; checkpoints become one file
        per process); ``"local"``: this process runs every member.

    Example::

        >>> import jax
        >>> from superstat.scenes import PureGas
        >>> run = simulate(jax.random.key(0), PureGas(r=0.5), n_particles=1024,
        ...                times=[0.0, 2.0], dtype="float32")
        >>> run.velocities.shape
        (1, 2, 1024)
    """
    check_scene(scene)
    if not isinstance(observe, str) and not (
            isinstance(observe, (tuple, list)) and all(isinstance(o, str) for o in observe)):
        raise ValueError(f"observe must be a name or a tuple of names, any of "
                         f"{sorted(OBSERVABLES)}, got {observe!r}")
    method, fraction = _scheme_arguments(scheme, method, fraction)
    cfg = make_config(scene, n_particles=n_particles, method=method, fraction=fraction,
                      n_impurities=n_impurities, dtype=dtype, observe=observe)
    check_scene_dtype(scene, cfg.dtype)
    names = (observe,) if isinstance(observe, str) else tuple(observe)
    requested = backend
    n_e, (backend, reason), t_arr, ecf_k, hist_edges, checkpoint = _check_inputs(
        cfg, key, names, n_ensembles=n_ensembles, init_state=init_state, backend=backend,
        times=times, ecf_k=ecf_k, hist_edges=hist_edges, checkpoint=checkpoint,
        checkpoint_every=checkpoint_every, resume=resume,
    )
    scene = sweep_of(scene, n_e)  # fixed fields of a sweep repeated for every member
    axis = scene_axis(scene, n_e)
    _check_size(cfg, n_e, t_arr.size, names, ecf_k, hist_edges)  # before any table is built
    rules_for(scene).check(scene, cfg)
    # what the compiled loops cannot take (a scene of > 3 species, a given sharding)
    backend, reason = _numba_or_fallback(backend, reason, requested, scene, cfg, n_e, sharding)
    check_choice("processes", processes, ("auto", "local"))
    if processes == "auto" and jax.process_count() > 1:
        from superstat.collisions.multiprocess import simulate_across_processes

        return simulate_across_processes(
            simulate, member_keys(key, n_e), scene, axis, n_ensembles=n_e,
            checkpoint=checkpoint, n_particles=n_particles, times=times, method=method,
            fraction=fraction, n_impurities=n_impurities, dtype=dtype, observe=observe,
            init_state=init_state, ecf_k=ecf_k, hist_edges=hist_edges, progress=progress,
            checkpoint_every=checkpoint_every, resume=resume, sharding=sharding,
            backend=backend,
        )
    sharding = None if backend == "numba" else resolve_sharding(sharding, n_e)
    sched = stop_schedule(cfg, t_arr, checkpoint_every=None if checkpoint is None
                          else checkpoint_every)
    ens = init_ensemble(key, scene, cfg, n_e, sharding, jax_stream=backend != "numba")
    observer = make_observer(cfg, names, ens.scene_axis, ecf_k, hist_edges)
    key_data = np.asarray(jax.random.key_data(ens.keys))
    fp = _checkpoint.fingerprint(cfg, scene, sched.units, n_e, key_data, names)
    if backend == "numba":  # another stream: a JAX-backend checkpoint must not resume here
        fp.settings["backend"] = repr(backend)
    states, done, obs = _resume(checkpoint if resume else None, ens, observer, fp, sched,
                                sharding)
    if backend == "numba":
        states, step_to = host_states(states), numba_stepper(scene, cfg, key_data, n_e)
    else:
        step_to = jax_stepper(ens, cfg, sched.big)
    save = None
    if checkpoint is not None:
        def save(s, u, o):
            _save(checkpoint, s, key_data, u, o, fp)
    _, obs = run_loop(states, step_to, observer, ens.scene, sched, done=done, obs=obs,
                      save=save, progress=progress)
    return _assemble(obs, sched, cfg, scene, ens.scene_axis, method=method, backend=backend,
                     ecf_k=ecf_k, hist_edges=hist_edges, backend_reason=reason)
