r"""An impurity in a cooling Maxwell fluid: the ``p -> 0`` limit of the mixture.

Ben-Naim & Krapivsky, Phys. Rev. E 66, 011309 (2002); seed Eq. (3) and
Appendix B; docs/theory.md §4. Velocities are measured in units where
the fluid has unit variance (fluid scaling state Eq. (2)); ``t`` counts
impurity collisions.

* Fluid: ``P = (1 - r)/2``. Impurity mass ``M``, fluid mass ``m``, restitution
  ``r0``: ``w' = Q w + (1 - Q) v``, ``Q = 1 - (1 + r0) m/(m + M) = (M/m - r0)/(M/m + 1)``.
* Scaled cf ``g(z)``: ``-P(1-P) z g' + g = g(Q z) f((1 - Q) z)``, ``f(z) = (1 + |z|) e^-|z|``.
* For ``Q >= 0`` the ansatz ``g = e^-z sum_n A_n z^n`` gives Eq. (B3),
  ``A_n = [Q^(n-1)(1-Q) - P(1-P)] / [1 - Q^n - n P(1-P)] A_(n-1)``, ``A_0 = A_1 = 1``.
* Velocity space, Eq. (3): ``P(c) = sum_m B^(m) (1 + c^2)^-m``. Here ``B^(m)`` is
  given in units of the fluid prefactor ``2/pi``, so the fluid itself has
  ``B^(2) = 1`` and Eq. (B2) reads ``B^(2) = 1 - 3 A_2 + 3 A_3``; closed form
  ``B^(2) = (1 - Q)^3 / (1 - Q^3 - 3 P(1-P))``.

Truncation rule (documented choice). The power series is only the analytic
part of ``g``: the equation also admits a non-analytic term ``|z|^s*`` with
``s*`` the root of ``1 - Q^s - s P(1 - P) = 0`` -- exactly where the
denominator of Eq. (B3) changes sign. Terms ``A_n z^n`` with ``n > s*`` are of
higher order than a term the ansatz cannot represent, and near ``n = s*``
they are inflated by the small denominator; so the series is cut at
``N* = floor(s*)`` (all denominators up to ``N*`` positive), or at the static
``n_max`` if smaller. At ``r = 0.95`` (``P(1-P) = 0.024``) this gives
``N* ~ 30..40``, the "n = 20..30" of the literature. With complete terms
``n <= N*``, ``P(c)`` is exactly normalised and has second moment ``theta`` for
every ``N* >= 2`` (tested).

Domain: the ansatz needs ``Q >= 0`` (for ``Q < 0``, ``g(Qz) = g(|Q|z)`` and the
exponentials do not match): a ``ValueError`` is raised there. It also needs
``Q < Q_c = sqrt((1 + r^2)/2)``, where ``theta`` diverges (the impurity stops
cooling with the fluid).

For any sign of ``Q`` the stationary impurity law is that of the perpetuity
``W = U (Q W' + (1 - Q) V)``, ``U = exp(P(1-P) E)``, ``E ~ Exp(1)``, ``V`` ~ Eq. (2)
(the ``g`` equation integrated with the bounded solution); its ``c^-4`` tail
amplitude is ``(1 - Q)^3 / (1 - |Q|^3 - 3 P(1-P))`` in fluid units
(:func:`impurity_tail_amplitude`), which equals ``B^(2)`` for ``Q >= 0``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from superstat._validation import check_int, is_concrete
from superstat.theory._checks import check_positive_all, check_range_all

__all__ = [
    "impurity_species_theory",
    "impurity_PQ",
    "impurity_A",
    "impurity_truncation",
    "impurity_B",
    "impurity_B2",
    "impurity_B2_closed",
    "impurity_theta",
    "impurity_critical_Q",
    "impurity_pdf",
    "impurity_tail_amplitude",
]


def impurity_PQ(r, r0, mass_ratio):
    """``(P, Q)`` of Ben-Naim & Krapivsky, seed Eq. (B1).

    ``P = (1 - r)/2`` (fluid restitution ``r``); ``Q = (M/m - r0)/(M/m + 1)`` for an
    impurity of mass ``M = mass_ratio * m`` and impurity-fluid restitution ``r0``.
    A light impurity (``mass_ratio -> 0``) has ``Q -> -r0 < 0``.
    """
    check_range_all("r", r, 0.0, 1.0)
    check_range_all("r0", r0, 0.0, 1.0)
    check_positive_all("mass_ratio", mass_ratio)
    r = jnp.asarray(r, dtype=jnp.result_type(float, r))
    mu = jnp.asarray(mass_ratio, dtype=r.dtype)
    return (1.0 - r) / 2.0, (mu - r0) / (mu + 1.0)


def impurity_critical_Q(r):
    """``Q_c = sqrt((1 + r^2)/2)``: ``theta`` diverges as ``Q -> Q_c`` (heavy impurity)."""
    check_range_all("r", r, 0.0, 1.0)
    return jnp.sqrt((1.0 + jnp.asarray(r, dtype=jnp.result_type(float, r)) ** 2) / 2.0)


def _PQ_checks(P, Q, *, allow_negative_Q=False, below_Qc=False):
    check_range_all("P", P, 0.0, 0.5)
    if allow_negative_Q:
        check_range_all("Q", Q, -1.0, 1.0)
        return
    try:
        check_range_all("Q", Q, 0.0, 1.0)
    except ValueError as exc:
        raise ValueError(
            f"{exc}: the series of Eq. (B3) holds only for Q >= 0 (impurity mass M >= r0 m); "
            "for Q < 0 use impurity_theta, impurity_tail_amplitude or impurity_population"
        ) from None
    if below_Qc and is_concrete(P) and is_concrete(Q):
        Pa, Qa = np.asarray(P, float), np.asarray(Q, float)
        Qc = np.sqrt(1.0 - 2.0 * Pa * (1.0 - Pa))
        if np.any(Qa >= Qc):
            raise ValueError(
                f"Q must be < Q_c = sqrt(1 - 2P(1-P)) (= {np.min(Qc):g}), got {np.max(Qa):g}: "
                "the impurity does not reach a scaling state with finite temperature ratio"
            )


def _ratios(n_max, P, Q):
    n = jnp.arange(2, n_max + 1, dtype=jnp.result_type(float, P))
    Pp = P * (1.0 - P)
    num = Q ** (n - 1.0) * (1.0 - Q) - Pp
    den = 1.0 - Q**n - n * Pp
    return num, den


def impurity_A(n_max, P, Q):
    """Coefficients ``A_0 .. A_n_max`` of Eq. (B3) (``A_0 = A_1 = 1``), ``Q >= 0``.

    Returns the raw recursion (no truncation); see :func:`impurity_truncation`.
    """
    check_int("n_max", n_max, 1, 170)
    _PQ_checks(P, Q)
    P = jnp.asarray(P, dtype=jnp.result_type(float, P))
    Q = jnp.asarray(Q, dtype=P.dtype)
    num, den = _ratios(n_max, P, Q)
    tail = jnp.cumprod(num / den)
    return jnp.concatenate([jnp.ones(2, P.dtype), tail])


def impurity_truncation(n_max, P, Q):
    """``N* = min(n_max, floor(s*))``: the last ``n`` kept (all Eq. (B3) denominators > 0 up
    to it)."""
    check_int("n_max", n_max, 1, 170)
    _PQ_checks(P, Q)
    P = jnp.asarray(P, dtype=jnp.result_type(float, P))
    _, den = _ratios(n_max, P, jnp.asarray(Q, dtype=P.dtype))
    return 1 + jnp.sum(jnp.cumprod(den > 0))


def _kept_A(n_max, P, Q):
    P = jnp.asarray(P, dtype=jnp.result_type(float, P))
    Q = jnp.asarray(Q, dtype=P.dtype)
    num, den = _ratios(n_max, P, Q)
    keep = jnp.cumprod(den > 0).astype(P.dtype)
    safe_den = jnp.where(keep > 0, den, 1.0)
    tail = jnp.cumprod(jnp.where(keep > 0, num / safe_den, 0.0))
    return jnp.concatenate([jnp.ones(2, P.dtype), tail * keep])


def _re_power_coeffs(n_max):
    """``d[n, k]``: coefficient of ``y^k`` in ``Re (1 + i c)^(n+1)`` with ``c^2 = y - 1``."""
    d = np.zeros((n_max + 1, n_max + 2))
    for n in range(n_max + 1):
        N = n + 1
        poly = [0] * (N // 2 + 1)
        for j in range(N // 2 + 1):
            coef = math.comb(N, 2 * j) * (-1) ** j
            # (y - 1)^j
            for i in range(j + 1):
                poly[i] += coef * math.comb(j, i) * (-1) ** (j - i)
        d[n, : len(poly)] = np.array([float(x) for x in poly])
    return d


def impurity_B(m, P, Q, *, n_max=40):
    """Coefficient ``B^(m)`` of ``(1 + c^2)^-m`` in Eq. (3), in units of ``2/pi``.

    ``B^(m) = (1/2) sum_n A_n n! d_(n, n+1-m)`` over the kept ``n`` (``m - 1 <= n <= 2m - 1``),
    ``d`` the coefficients of ``Re (1 + i c)^(n+1)`` in powers of ``1 + c^2``;
    ``B^(1) = 0`` and ``B^(2)`` is Eq. (B2). Needs ``0 <= Q < Q_c``.
    ``m`` may be an int or an integer array (static values). Precision: the sum
    cancels strongly; in float64 ``B^(m)`` carries an absolute error of roughly
    ``4^m * 1e-16`` (about 1e-8 at ``m = 20``); :func:`impurity_pdf` avoids this.
    """
    check_int("n_max", n_max, 3, 170)
    _PQ_checks(P, Q, below_Qc=True)
    ms = np.atleast_1d(np.asarray(m))
    if not np.issubdtype(ms.dtype, np.integer) or np.any(ms < 1) or np.any(ms > n_max + 1):
        raise ValueError(f"m must be integers in [1, n_max + 1 = {n_max + 1}], got {m!r}")
    A = _kept_A(n_max, P, Q)
    d = _re_power_coeffs(n_max)
    fact = np.array([float(math.factorial(n)) for n in range(n_max + 1)])
    W = np.zeros((ms.size, n_max + 1))
    for row, mm in enumerate(ms):
        for n in range(n_max + 1):
            k = n + 1 - mm
            if 0 <= k < d.shape[1]:
                W[row, n] = 0.5 * fact[n] * d[n, k]
    out = jnp.asarray(W, dtype=A.dtype) @ A
    return out[0] if np.ndim(m) == 0 else out


def _B2_checks(P, Q):
    """``0 <= Q`` and ``1 - Q^3 - 3 P(1-P) > 0`` (which implies ``Q < Q_c``).

    Where the Eq. (B3) denominator at n = 3 is <= 0 the impurity's own tail
    ``|c|^-(s*+1)`` with ``s* <= 3`` dominates (module docstring), so ``B^(2)``
    is no tail amplitude: the formula would give a negative or infinite value.
    """
    _PQ_checks(P, Q)
    if is_concrete(P) and is_concrete(Q):
        Pa, Qa = np.broadcast_arrays(np.asarray(P, float), np.asarray(Q, float))
        Pp = Pa * (1.0 - Pa)
        den = 1.0 - Qa**3 - 3.0 * Pp
        if np.any(den <= 0):
            i = np.unravel_index(np.argmin(den), den.shape)
            q3 = float(np.cbrt(1.0 - 3.0 * Pp[i]))
            qc = float(np.sqrt(1.0 - 2.0 * Pp[i]))
            raise ValueError(
                f"Q must be < (1 - 3P(1-P))^(1/3) = {q3:g} for P = {float(Pa[i]):g} "
                f"(and so below Q_c = {qc:g}), got {float(Qa[i]):g}: there 1 - Q^3 - 3P(1-P) <= 0, "
                "the impurity's own tail |c|^-(s*+1), s* <= 3, dominates and B^(2) is not an "
                "amplitude (see impurity_tail_amplitude)"
            )


def impurity_B2(P, Q):
    """``B^(2) = 1 - 3 A_2 + 3 A_3``, seed Eq. (B2) via Eq. (B3) (units of ``2/pi``).

    Needs ``0 <= Q`` and ``1 - Q^3 - 3P(1-P) > 0`` (so ``Q < Q_c``); outside,
    ``ValueError``.
    """
    _B2_checks(P, Q)
    A = impurity_A(3, P, Q)
    return 1.0 - 3.0 * A[2] + 3.0 * A[3]


def impurity_B2_closed(P, Q):
    """Closed form of Eq. (B2): ``(1 - Q)^3 / (1 - Q^3 - 3 P (1 - P))``.

    Same domain as :func:`impurity_B2`: ``0 <= Q``, ``1 - Q^3 - 3P(1-P) > 0``.
    """
    _B2_checks(P, Q)
    P = jnp.asarray(P, dtype=jnp.result_type(float, P))
    return (1.0 - Q) ** 3 / (1.0 - Q**3 - 3.0 * P * (1.0 - P))


def impurity_theta(P, Q):
    """Temperature ratio ``theta = <w^2>/<v^2> = (1 - Q)^2 / (1 - Q^2 - 2 P(1-P))``, any
    sign of ``Q``.

    ``T_imp/T_fluid = (M/m) theta``. ``inf`` for ``|Q| >= Q_c`` (no finite ratio:
    the impurity temperature decays more slowly than the fluid's).
    """
    _PQ_checks(P, Q, allow_negative_Q=True)
    P = jnp.asarray(P, dtype=jnp.result_type(float, P))
    den = 1.0 - Q**2 - 2.0 * P * (1.0 - P)
    return jnp.where(den > 0, (1.0 - Q) ** 2 / jnp.where(den > 0, den, 1.0), jnp.inf)


def impurity_tail_amplitude(P, Q):
    """Amplitude of the impurity's ``c^-4`` tail in units of the fluid's (``2/pi``), any sign
    of ``Q``.

    ``(1 - Q)^3 / (1 - |Q|^3 - 3P(1-P))`` (from the perpetuity representation; the
    tail of a sum of ``(|Q| U)``-damped copies of ``(1 - Q) U V``). Equals
    ``B^(2)`` of Eq. (B2) for ``Q >= 0``; ``inf`` when the denominator is <= 0
    (then the impurity's own tail ``c^-(s*+1)``, ``s* < 3``, dominates).
    """
    _PQ_checks(P, Q, allow_negative_Q=True)
    P = jnp.asarray(P, dtype=jnp.result_type(float, P))
    den = 1.0 - jnp.abs(Q) ** 3 - 3.0 * P * (1.0 - P)
    return jnp.where(den > 0, (1.0 - Q) ** 3 / jnp.where(den > 0, den, 1.0), jnp.inf)


def impurity_pdf(c, P, Q, *, n_max=40, optimal=True):
    """Impurity velocity density Eq. (3), fluid units, truncated as described in the module.

    Evaluated as ``(1/pi) Re sum_(n <= N*) A_n n! (1 - i c)^-(n+1)`` -- the inverse
    Fourier transform of the kept terms of ``e^-|z| sum A_n |z|^n``, identical to
    ``sum_m B^(m)(1 + c^2)^-m`` with all ``m`` up to ``N* + 1``. Exactly normalised,
    second moment ``theta``. Accurate as ``c -> inf``; near ``c = 0`` it misses the
    non-analytic part of ``g`` (an error that falls like ``(1 + c^2)^-(s*+1)/2``).
    Needs ``0 <= Q < Q_c``.
    """
    check_int("n_max", n_max, 3, 170)
    _PQ_checks(P, Q, below_Qc=True)
    c = jnp.asarray(c, dtype=jnp.result_type(float, c))
    A = _kept_A(n_max, P, Q).astype(c.dtype)
    n = jnp.arange(n_max + 1, dtype=c.dtype)
    logfact = jax.scipy.special.gammaln(n + 1.0)
    cc = c[..., None]
    mag = jnp.exp(logfact - 0.5 * (n + 1.0) * jnp.log1p(cc * cc))
    terms = A * mag * jnp.cos((n + 1.0) * jnp.arctan(cc))
    if not optimal:
        return jnp.sum(terms, axis=-1) / math.pi
    # optimal truncation: stop at the smallest kept term |A_n| n! (1 + c^2)^-(n+1)/2, n >= 3
    size = jnp.where((n >= 3) & (A != 0), jnp.abs(A) * mag, jnp.inf)
    n_opt = jnp.where(jnp.all(jnp.isinf(size), axis=-1), n_max, jnp.argmin(size, axis=-1))
    use = n <= n_opt[..., None]
    return jnp.sum(jnp.where(use, terms, 0.0), axis=-1) / math.pi


def impurity_species_theory(scene) -> dict:
    """``{"fluid", "impurity": SpeciesTheory}`` of an :class:`~superstat.scenes.Impurity` (§4).

    The fluid is the pure gas (``s = 3``, Student-t). The impurity's tail
    exponent is 3, the fluid's, when ``1 - |Q|^3 - 3P(1-P) > 0`` (§4.5), else the
    Kesten root of ``|Q|^s = 1 - s P(1-P)`` in (2, 3]; its law is the fluid's,
    rescaled, when ``|Q| = P`` or ``1 - P`` (§10.1). ``extra``: P, Q, theta,
    ``T_imp/T_fluid``, the ``c^-4`` tail amplitude, whether Eq. (B3) applies.
    """
    import math

    from superstat.theory.mixture import NO_STUDENT_T, SpeciesTheory

    r, r0, mu = float(scene.r), float(scene.r0), float(scene.mass_ratio)
    P, Q = (float(x) for x in impurity_PQ(r, r0, mu))
    Pp = P * (1.0 - P)
    theta = float(impurity_theta(P, Q))
    amp = float(impurity_tail_amplitude(P, Q))
    if 1.0 - abs(Q) ** 3 - 3.0 * Pp > 0:
        s = 3.0
    else:  # Kesten-Goldie root of |Q|^s = 1 - s P(1-P) in (2, 3]
        lo, hi = 2.0, 3.0
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if abs(Q) ** mid - (1.0 - mid * Pp) > 0:
                hi = mid
            else:
                lo = mid
        s = 0.5 * (lo + hi)
    # |Q| = P or 1 - P: the impurity law is the fluid's, rescaled (docs/theory.md §10.1)
    same = min(abs(abs(Q) - P), abs(abs(Q) - (1.0 - P))) < 1e-12
    extra = {
        "P": P,
        "Q": Q,
        "theta": theta,
        "T_imp_over_T_fluid": mu * theta,
        "tail_amplitude": amp,
        "series_B3_applies": Q >= 0,
    }
    fluid = SpeciesTheory("fluid", 3.0, 3.0, 2.0, True,
                          "the fluid is the pure gas: Student-t, n = 3, sigma = 2", {})
    note = (
        "|Q| = P or 1 - P: the impurity's law is the fluid's, rescaled: Student-t, n = 3"
        if same
        else NO_STUDENT_T + "; its law is Eq. (3), a sum of (1 + c^2)^-m terms (Q >= 0), or the "
        "perpetuity of docs/theory.md §4.5 (any Q)"
    )
    if not math.isfinite(amp):
        note += (
            f"; 1 - |Q|^3 - 3P(1-P) <= 0, so the fluid-driven c^-4 tail has no finite "
            f"amplitude (tail_amplitude = inf): the impurity's own tail c^-(s+1) with "
            f"s = {s:.4g} < 3 dominates (docs/theory.md §4.5)")
    imp = SpeciesTheory("impurity", s, s, 0.5 * (s + 1.0), same, note, extra)
    return {"fluid": fluid, "impurity": imp}
