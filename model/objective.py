"""Compiled batch objective: the exact maximum |dynamic tyre load| over a raised-cosine bump.

``max_abs_dtl(designs, bump, mb, mw)`` is the optimisers' objective. For every row
``[kt, ks, cs]`` it returns max_t |DTL(t)| in N, DTL = kt (x_w - x_r), for the quarter car

    mb xb'' + ks (xb - xw) + cs (xb' - xw') = 0
    mw xw'' - ks (xb - xw) - cs (xb' - xw') + kt (xw - xr) = 0

at rest before the bump, driven by x_r = a (1 - cos(w (t - t0))) for t0 <= t <= t0 + T
(T = d / V, w = 2 pi / T) and x_r = 0 otherwise.

Method (no ODE integration, no time-stepping error):

* The characteristic polynomial is

      mb mw s^4 + cs (mb + mw) s^3 + (ks (mb + mw) + kt mb) s^2 + cs kt s + ks kt = 0.

  It is factored into two real quadratics by Bairstow's iteration started from the undamped
  modes (restarted from Aberth-Ehrlich roots if that ever fails), so complex pairs, real
  roots and ``cs = 0`` are handled alike.
* The road-to-DTL transfer function is G(s) = kt^2 (mb s^2 + cs s + ks) / P(s) - kt with
  G(0) = 0. With tau = t - t0, residues r_i at the poles lambda_i and unit amplitude,

      during the bump:  DTL(tau) = -Re(G(i w) e^{i w tau}) + sum_i beta_i e^{lambda_i tau},
                        beta_i = r_i w^2 / (lambda_i (lambda_i^2 + w^2))
                        (the modal amplitudes that make the state zero at tau = 0),
      after the bump:   DTL(tau) = sum_i beta_i (e^{lambda_i T} - 1) e^{lambda_i (tau - T)}.

  Conjugate poles are merged into one term of twice the amplitude. Everything is linear in
  ``a``: the kernel works at unit amplitude and the result is multiplied by |a| at the end,
  so doubling ``a`` doubles the result exactly.
* DTL is sampled on an adaptive grid: ``SAMPLES_PER_PERIOD`` samples per period of the
  fastest term that still matters (the bump's cosine during the bump, and every mode whose
  modulus is at least ``NEGLIGIBLE_TERM`` times the maximum so far; moduli never grow), so a
  mode that has died out no longer sets the step, and a slow bump costs a few samples per
  period of its own once the transients have decayed. The grid lands on the bump end exactly;
  each term advances by one complex multiplication per step. A sampled peak of |DTL| is
  screened by the parabola through its three samples, whose error is bounded by the third
  derivative (|lambda|^3 times the term moduli); a peak that may beat the running maximum is
  buffered (``PEAK_CANDIDATES``) or refined at once by safeguarded Newton iteration on
  d DTL / dt on the analytic expression (golden section if the bracket has no sign change).
  The value returned is the exact local maximum, not a grid value. With G(s) written as
  -kt s^2 Q(s) / P(s), a slow bump (|G(i w)| << kt) loses no digits to cancellation.
* Sampling stops, certified, once sum |term| (a bound on the rest of the phase) and, during
  the bump, sum_i |gamma_i| (gamma_i = beta_i (e^{lambda_i T} - 1), the bound on the free
  response) are below the running maximum: no later peak can be larger. Otherwise it stops
  at the free-response window (``FREE_RESPONSE_CAP`` s after the bump end, or
  ``FREE_RESPONSE_PERIODS`` periods of the slowest mode if longer; an undamped design, whose
  free response never decays), or at the work budget of ``MAX_SAMPLES`` samples and
  ``MAX_REFINEMENTS`` refinements per design. Such a design is not certified: its value is the
  maximum over what was followed, and ``max_abs_dtl_details`` flags it (``capped``,
  ``truncated``) with an upper bound on the true maximum (``bound``) and the sample count.
* If two poles nearly coincide (near-critical damping of a mode) or a pole sits on the forcing
  frequency (``cs = 0`` resonance), the residues cancel badly. Those designs use an exact
  discretisation instead: the 4-state system augmented with the 3-state cosine generator is
  propagated with its matrix exponential (scaling and squaring), the bound after the bump is
  the mechanical energy (|DTL| <= sqrt(2 kt E), E non-increasing for cs >= 0), and peaks are
  refined by Newton iteration with the exact state at the trial time. Its uniform grid is
  capped at ``MAX_STATE_SPACE_SAMPLES`` samples.
* Batches of ``PARALLEL_MIN_DESIGNS`` rows or more are split over ``numba.get_num_threads()``
  threads running the ``nogil`` kernel; smaller ones run on the calling thread. (A numba
  ``parallel=True``/prange loop was measured too: the same throughput on large batches, but
  longer compilation, small batches collapsing on a loaded machine when the OpenMP barrier
  waits for a descheduled thread, and GNU OpenMP is not fork-safe.) Every kernel is compiled
  with ``cache=True`` (the cache lands in ``model/__pycache__``) and ``nogil=True``. Each row is
  computed the same way on either path, so a row's result does not depend on its batch.

Why one file of ~1,200 lines, against the layout's 100-400 per module: numba's on-disk cache
is invalidated only by a change to the cached function's own source file, not to the files
of the kernels it calls ("Cache invalidation fails to recognize changes in symbols defined
in a different file", numba's *Notes on Caching*; numba/numba#8396 is still open). Split into
a package of poles, modal and state-space modules (tried, bit-identical results), an edit to
``modal.py`` left the batch kernel serving the old compiled code until ``batch.py`` itself
changed. Kept as one compilation unit,
every edit recompiles everything that depends on it; the sections below (poles, modal path,
state-space path, per design and batch, public API) are its modules in all but file.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit

from .limits import (
    BUMP_HALF_HEIGHT,
    BUMP_LENGTH,
    BUMP_SPEED,
    BUMP_START,
    DAMPING,
    MASS,
    SUSPENSION_STIFFNESS,
    TYRE_STIFFNESS,
)

DESIGN_NAMES = ("kt", "ks", "cs")
_DESIGN_LIMITS = {"kt": TYRE_STIFFNESS, "ks": SUSPENSION_STIFFNESS, "cs": DAMPING}

__all__ = [
    "FREE_RESPONSE_CAP",
    "FREE_RESPONSE_PERIODS",
    "MAX_SAMPLES",
    "MAX_STATE_SPACE_SAMPLES",
    "MAX_REFINEMENTS",
    "NEGLIGIBLE_TERM",
    "SAMPLES_PER_PERIOD",
    "PEAK_CANDIDATES",
    "PARALLEL_MIN_DESIGNS",
    "ObjectiveDetails",
    "max_abs_dtl",
    "max_abs_dtl_details",
]

FREE_RESPONSE_CAP = 60.0
"""Seconds the free response after the bump end is followed at least before giving up on
proving that it has decayed (undamped designs); longer if FREE_RESPONSE_PERIODS periods of the
slowest mode take longer."""

FREE_RESPONSE_PERIODS = 20.0
"""Periods of the slowest mode the free response is followed at least (see above)."""

MAX_SAMPLES = 100_000
"""Hard cap on the grid samples of one design on the modal path (the usual one), so that one
design costs at most a few milliseconds whatever its admissible inputs (README, "Admissible
inputs", gives the measured worst case). A design that needs more (a mode damped below about
1e-4 of critical that is still large long after the bump, or a long bump with such a mode) is
flagged ``truncated`` and not certified."""

MAX_STATE_SPACE_SAMPLES = 40_000
"""The same cap on the exact-discretisation path (a 7x7 step per sample, about 5x dearer)."""

MAX_REFINEMENTS = 1000
"""Hard cap on the Newton refinements of sampled peaks per design (an undamped response has a
peak of nearly the same height every period); beyond it the design is flagged ``truncated``."""

NEGLIGIBLE_TERM = 1e-13
"""A modal term whose modulus is below this fraction of the maximum so far no longer sets the
grid step (it changes the result by less than that fraction; peaks are refined on the full
expression)."""

SAMPLES_PER_PERIOD = 24
"""Grid samples per period of the fastest mode (or of the bump's cosine, if faster)."""

PEAK_CANDIDATES = 16
"""Largest sampled local maxima of |DTL| kept for refinement."""

PARALLEL_MIN_DESIGNS = 1024
"""Batches at least this large are split over ``numba.get_num_threads()`` Python threads (the
compiled kernel releases the GIL); smaller ones (a swarm's 70 particles) run on the calling
thread, where starting threads would cost more than it saves."""

_POLE_SEPARATION_TOL = 1e-3  # relative pole distance below which the modal sum is not used
_METHOD_AUTO = 0
_METHOD_STATE_SPACE = 1
FLAG_CAPPED = 1
FLAG_STATE_SPACE = 2
FLAG_ROOTS_FAILED = 4
FLAG_TRUNCATED = 8


# ----------------------------------------------------------------------------- poles


@njit(cache=True, nogil=True)
def _characteristic_coefficients(kt, ks, cs, mb, mw):
    """Monic characteristic polynomial s^4 + c3 s^3 + c2 s^2 + c1 s + c0 (rad/s units)."""
    m = mb * mw
    c3 = cs * (mb + mw) / m
    c2 = (ks * (mb + mw) + kt * mb) / m
    c1 = cs * kt / m
    c0 = ks * kt / m
    return c3, c2, c1, c0


@njit(cache=True, nogil=True)
def _bairstow_quartic(c3, c2, c1, c0, u, v):
    """Factor s^4 + c3 s^3 + c2 s^2 + c1 s + c0 = (s^2 + u s + v)(s^2 + e s + f).

    Newton iteration on the remainder (R s + S) of the division by s^2 + u s + v.
    Returns (u, v, e, f, converged); the caller checks the roots' backward error.
    """
    converged = False
    for _ in range(100):
        e = c3 - u
        f = c2 - u * e - v
        r = c1 - u * f - v * e
        s = c0 - v * f
        dr_du = -f - u * (u - e) + v
        dr_dv = u - e
        ds_du = -v * (u - e)
        ds_dv = v - f
        det = dr_du * ds_dv - dr_dv * ds_du
        if det == 0.0 or not math.isfinite(det):
            break
        du = (-r * ds_dv + s * dr_dv) / det
        dv = (-s * dr_du + r * ds_du) / det
        u += du
        v += dv
        if abs(du) <= 1e-13 * (abs(u) + math.sqrt(abs(v))) and abs(dv) <= 1e-13 * abs(v):
            converged = True
            break
    # The cofactor from the products (v f = c0, u f + v e = c1) or from the sums
    # (u + e = c3, f + u e + v = c2), whichever cancels less: with very spread roots (a
    # locked damper) the sums lose every digit of the small factor.
    f = c0 / v if v != 0.0 else c2 - u * (c3 - u) - v
    e_sum = c3 - u
    e_prod = (c1 - u * f) / v if v != 0.0 else e_sum
    loss_sum = (abs(c3) + abs(u)) / max(abs(e_sum), 1e-300)
    loss_prod = (abs(c1) + abs(u * f)) / max(abs(c1 - u * f), 1e-300)
    e = e_sum if loss_sum <= loss_prod else e_prod
    ok = converged and math.isfinite(u) and math.isfinite(v) and v > 0.0 and f > 0.0
    ok = ok and math.isfinite(e) and math.isfinite(f)
    return u, v, e, f, ok


@njit(cache=True, nogil=True)
def _polish_root(c3, c2, c1, c0, roots, k):
    """Two Newton steps on the full quartic (factors of very spread roots lose digits)."""
    z = roots[k]
    for _ in range(2):
        p = (((z + c3) * z + c2) * z + c1) * z + c0
        dp = ((4.0 * z + 3.0 * c3) * z + 2.0 * c2) * z + c1
        if dp == 0:
            return
        step = p / dp
        if not abs(step) <= 1e-6 * abs(z):
            return  # not a small correction: leave the root to the accuracy check
        z = z - step
    roots[k] = z


@njit(cache=True, nogil=True)
def _roots_are_accurate(c3, c2, c1, c0, roots):
    """Backward error |p(z)| / sum_k |c_k| |z|^k of every root below 1e-10."""
    for k in range(4):
        z = roots[k]
        p = (((z + c3) * z + c2) * z + c1) * z + c0
        r = abs(z)
        size = (((r + abs(c3)) * r + abs(c2)) * r + abs(c1)) * r + abs(c0)
        if not abs(p) <= 1e-10 * size:
            return False
    return True


@njit(cache=True, nogil=True)
def _quadratic_roots(u, v, roots, k):
    """Roots of s^2 + u s + v into roots[k], roots[k+1]; True if they are a conjugate pair."""
    disc = u * u - 4.0 * v
    if disc < 0.0:
        im = 0.5 * math.sqrt(-disc)
        roots[k] = complex(-0.5 * u, im)
        roots[k + 1] = complex(-0.5 * u, -im)
        return True
    q = -0.5 * (u + math.copysign(math.sqrt(disc), u))
    roots[k] = complex(q, 0.0)
    roots[k + 1] = complex(v / q, 0.0)
    return False


@njit(cache=True, nogil=True)
def _root_bound(c3, c2, c1, c0):
    """Fujiwara's bound on |root| of the monic quartic (rad/s)."""
    return 2.0 * max(abs(c3), math.sqrt(abs(c2)), abs(c1) ** (1.0 / 3.0), (0.5 * abs(c0)) ** 0.25)


@njit(cache=True, nogil=True)
def _aberth_quartic(c3, c2, c1, c0, roots):
    """All 4 roots by the Aberth-Ehrlich iteration (start for Bairstow when that fails)."""
    radius = 0.5 * _root_bound(c3, c2, c1, c0)
    for k in range(4):
        angle = 0.4 + 0.5 * math.pi * k
        roots[k] = radius * complex(math.cos(angle), math.sin(angle))
    for _ in range(500):
        largest = 0.0
        for k in range(4):
            z = roots[k]
            p = (((z + c3) * z + c2) * z + c1) * z + c0
            dp = ((4.0 * z + 3.0 * c3) * z + 2.0 * c2) * z + c1
            if p == 0:
                continue
            ratio = p / dp
            repulsion = 0j
            for j in range(4):
                if j != k:
                    repulsion += 1.0 / (z - roots[j])
            step = ratio / (1.0 - ratio * repulsion)
            roots[k] = z - step
            largest = max(largest, abs(step) / (abs(z) + 1e-300))
        if largest < 1e-15:
            break


@njit(cache=True, nogil=True)
def _factor_from_roots(roots):
    """(u, v) of a real quadratic factor s^2 + u s + v built from the largest root."""
    k = 0
    for i in range(1, 4):
        if abs(roots[i]) > abs(roots[k]):
            k = i
    z = roots[k]
    if abs(z.imag) > 1e-6 * abs(z):
        return -2.0 * z.real, abs(z) ** 2
    partner = -1
    for i in range(4):  # pair a real root with the nearest other (nearly) real root
        if i != k and abs(roots[i].imag) <= 1e-6 * abs(roots[i]):
            if partner < 0 or abs(roots[i] - z) < abs(roots[partner] - z):
                partner = i
    if partner < 0:
        return -2.0 * z.real, z.real**2
    return -(z.real + roots[partner].real), z.real * roots[partner].real


@njit(cache=True, nogil=True)
def _poles(kt, ks, cs, mb, mw, roots):
    """The 4 poles (rad/s) into ``roots``; returns 0, or FLAG_ROOTS_FAILED.

    On failure ``roots`` holds four copies of i times the root bound, so the grid step chosen
    from them is still fine enough for the state-space path.
    """
    c3, c2, c1, c0 = _characteristic_coefficients(kt, ks, cs, mb, mw)
    # undamped modes: x^2 + c2 x + c0 = 0 with x = s^2
    disc = math.sqrt(max(c2 * c2 - 4.0 * c0, 0.0))
    omega_hi2 = 0.5 * (c2 + disc)
    omega_lo2 = c0 / omega_hi2
    for attempt in range(3):
        if attempt == 0:
            u0, v0 = cs / mw, omega_hi2  # wheel-hop mode
        elif attempt == 1:
            u0, v0 = cs / mb, omega_lo2  # body mode
        else:
            _aberth_quartic(c3, c2, c1, c0, roots)
            u0, v0 = _factor_from_roots(roots)
        u, v, e, f, ok = _bairstow_quartic(c3, c2, c1, c0, u0, v0)
        if ok:
            for k, pair in ((0, _quadratic_roots(u, v, roots, 0)),
                            (2, _quadratic_roots(e, f, roots, 2))):
                _polish_root(c3, c2, c1, c0, roots, k)
                if pair:
                    roots[k + 1] = roots[k].conjugate()
                else:
                    _polish_root(c3, c2, c1, c0, roots, k + 1)
            if _roots_are_accurate(c3, c2, c1, c0, roots):
                return 0
    bound = _root_bound(c3, c2, c1, c0)
    for k in range(4):
        roots[k] = complex(0.0, bound)
    return FLAG_ROOTS_FAILED


@njit(cache=True, nogil=True)
def _modal_sum_is_well_conditioned(roots, omega):
    for i in range(4):
        li = roots[i]
        if abs(li - 1j * omega) < _POLE_SEPARATION_TOL * omega:
            return False
        if abs(li + 1j * omega) < _POLE_SEPARATION_TOL * omega:
            return False
        for j in range(i + 1, 4):
            lj = roots[j]
            if abs(li - lj) < _POLE_SEPARATION_TOL * max(abs(li), abs(lj)):
                return False
    return True


# ----------------------------------------------------------------------------- modal path


@njit(cache=True, nogil=True)
def _modal_terms(kt, ks, cs, mb, mw, omega, duration, roots, lam, coef_bump, coef_free):
    """Fill the exponential terms of the unit-amplitude DTL; returns (n_free, ok).

    Bump phase: DTL(tau) = Re sum_{k <= n_free} coef_bump[k] exp(lam[k] tau), where term
    n_free is the forced cosine (lam = i omega). Free phase (tau' = tau - T):
    DTL = Re sum_{k < n_free} coef_free[k] exp(lam[k] tau').
    """
    m = mb * mw
    kt2 = kt * kt
    w2 = omega * omega
    n = 0
    for i in range(4):
        li = roots[i]
        if li.imag < 0.0:
            continue  # represented by its conjugate
        weight = 2.0 if li.imag > 0.0 else 1.0
        dp = 1.0 + 0j
        for j in range(4):
            if j != i:
                dp *= li - roots[j]
        residue = kt2 * ((mb * li + cs) * li + ks) / (m * dp)
        beta = weight * residue * w2 / (li * (li * li + w2))
        if li.imag == 0.0:
            beta = complex(beta.real, 0.0)
        lam[n] = li
        coef_bump[n] = beta
        coef_free[n] = beta * (np.exp(li * duration) - 1.0)
        n += 1
    jw = 1j * omega
    p_jw = (((jw + (cs * (mb + mw) / m)) * jw + (ks * (mb + mw) + kt * mb) / m) * jw
            + cs * kt / m) * jw + ks * kt / m
    # G = kt^2 (mb s^2 + cs s + ks) / P - kt, written without the cancellation of the two
    # terms at low frequency (a slow bump: |G| << kt): G = -kt s^2 Q(s) / P(s) with
    # Q = mb mw s^2 + cs (mb + mw) s + ks (mb + mw), divided by m like P.
    q_jw = (jw + cs * (mb + mw) / m) * jw + ks * (mb + mw) / m
    g_jw = -kt * jw * jw * q_jw / p_jw
    lam[n] = jw
    coef_bump[n] = -g_jw
    ok = True
    for k in range(n + 1):
        if not (math.isfinite(coef_bump[k].real) and math.isfinite(coef_bump[k].imag)):
            ok = False
    for k in range(n):
        if not (math.isfinite(coef_free[k].real) and math.isfinite(coef_free[k].imag)):
            ok = False
    return n, ok


@njit(cache=True, nogil=True)
def _modal_eval(tau, duration, lam, coef_bump, coef_free, n_free):
    """(DTL, dDTL/dtau, d2DTL/dtau2) at tau (s since the bump start), unit amplitude."""
    y0 = 0.0
    y1 = 0.0
    y2 = 0.0
    if tau <= duration:
        for k in range(n_free + 1):
            z = coef_bump[k] * np.exp(lam[k] * tau)
            zl = z * lam[k]
            y0 += z.real
            y1 += zl.real
            y2 += (zl * lam[k]).real
    else:
        tf = tau - duration
        for k in range(n_free):
            z = coef_free[k] * np.exp(lam[k] * tf)
            zl = z * lam[k]
            y0 += z.real
            y1 += zl.real
            y2 += (zl * lam[k]).real
    return y0, y1, y2


@njit(cache=True, nogil=True)
def _modal_refine(lo, mid, hi, sign, duration, lam, coef_bump, coef_free, n_free):
    """Local maximum of sign * DTL in [lo, hi] (sample at mid); returns (value, tau)."""
    _, d_lo, _ = _modal_eval(lo, duration, lam, coef_bump, coef_free, n_free)
    _, d_hi, _ = _modal_eval(hi, duration, lam, coef_bump, coef_free, n_free)
    d_lo *= sign
    d_hi *= sign
    xtol = 1e-12 * (hi - lo) + 1e-15
    if d_lo > 0.0 and d_hi < 0.0:
        x = mid
        for _ in range(60):
            y, d, dd = _modal_eval(x, duration, lam, coef_bump, coef_free, n_free)
            d *= sign
            dd *= sign
            if d > 0.0:
                lo = x
            else:
                hi = x
            if dd < 0.0:
                x_new = x - d / dd
            else:
                x_new = 0.5 * (lo + hi)
            if not (lo < x_new < hi):
                x_new = 0.5 * (lo + hi)
            step = abs(x_new - x)
            x = x_new
            if step <= xtol or hi - lo <= xtol:
                break
        y, _, _ = _modal_eval(x, duration, lam, coef_bump, coef_free, n_free)
        return sign * y, x
    return _golden_max(lo, hi, sign, duration, lam, coef_bump, coef_free, n_free)


@njit(cache=True, nogil=True)
def _golden_max(lo, hi, sign, duration, lam, coef_bump, coef_free, n_free):
    invphi = 0.6180339887498949
    a = lo
    b = hi
    c = b - invphi * (b - a)
    d = a + invphi * (b - a)
    fc = sign * _modal_eval(c, duration, lam, coef_bump, coef_free, n_free)[0]
    fd = sign * _modal_eval(d, duration, lam, coef_bump, coef_free, n_free)[0]
    for _ in range(80):
        if fc > fd:
            b = d
            d = c
            fd = fc
            c = b - invphi * (b - a)
            fc = sign * _modal_eval(c, duration, lam, coef_bump, coef_free, n_free)[0]
        else:
            a = c
            c = d
            fc = fd
            d = a + invphi * (b - a)
            fd = sign * _modal_eval(d, duration, lam, coef_bump, coef_free, n_free)[0]
        if b - a <= 1e-12 * (hi - lo):
            break
    if fc > fd:
        return fc, c
    return fd, d


@njit(cache=True, nogil=True)
def _weakest_candidate(cand_val, count):
    """Index of the smallest kept sampled peak."""
    k_min = 0
    for k in range(1, count):
        if cand_val[k] < cand_val[k_min]:
            k_min = k
    return k_min


@njit(cache=True, nogil=True)
def _grid_step(omega_ref, duration):
    """Uniform step (s) hitting the bump end exactly: SAMPLES_PER_PERIOD per fastest period."""
    dt_target = 2.0 * math.pi / (SAMPLES_PER_PERIOD * omega_ref)
    n_bump = max(int(math.ceil(duration / dt_target)), SAMPLES_PER_PERIOD)
    return duration / n_bump, n_bump


@njit(cache=True, nogil=True)
def _refine_margin(omega_ref, dt):
    """Relative margin under the best sample within which sampled peaks are refined."""
    return min(0.5, 4.0 * (1.0 - math.cos(0.5 * omega_ref * dt)) + 1e-3)


@njit(cache=True, nogil=True)
def _active_omega(lam, phasor, n_terms, floor, omega_min):
    """Fastest |lambda| (rad/s) among the terms whose modulus is at least ``floor``."""
    w = omega_min
    for k in range(n_terms):
        if abs(phasor[k]) >= floor:
            w = max(w, abs(lam[k]))
    return w


@njit(cache=True, nogil=True)
def _parabola_max(t0, y0, t1, y1, t2, y2):
    """(largest value, its time) of the parabola through three samples, t0 < t1 < t2."""
    d1 = (y1 - y0) / (t1 - t0)
    d2 = (y2 - y1) / (t2 - t1)
    curvature = (d2 - d1) / (t2 - t0)  # half the second derivative
    if not curvature < 0.0:
        return y1, t1
    t_v = 0.5 * (t0 + t1) - d1 / (2.0 * curvature)
    t_v = min(max(t_v, t0), t2)
    return y1 + d1 * (t_v - t1) + curvature * (t_v - t0) * (t_v - t1), t_v


@njit(cache=True, nogil=True)
def _keep_candidate(cand, count, val, lo, mid, hi, sign, slack, result, duration, lam,
                    coef_bump, coef_free, n_free):
    """Buffer a sampled peak; refine the one that cannot be kept if it may beat ``result``.

    ``cand`` rows are (value, lo, mid, hi, sign, slack); a peak may hide a true maximum up to
    value + slack. Returns (count, result, tau of result or -1 if unchanged, refinements).
    """
    tau_new = -1.0
    if count < PEAK_CANDIDATES:
        cand[count, 0], cand[count, 1], cand[count, 2] = val, lo, mid
        cand[count, 3], cand[count, 4], cand[count, 5] = hi, sign, slack
        return count + 1, result, tau_new, 0
    k = 0
    for c in range(1, count):
        if cand[c, 0] + cand[c, 5] < cand[k, 0] + cand[k, 5]:
            k = c
    if val + slack > cand[k, 0] + cand[k, 5]:  # the weakest kept peak leaves the buffer
        o_val, o_lo, o_mid, o_hi, o_sign, o_slack = (cand[k, 0], cand[k, 1], cand[k, 2],
                                                     cand[k, 3], cand[k, 4], cand[k, 5])
        cand[k, 0], cand[k, 1], cand[k, 2] = val, lo, mid
        cand[k, 3], cand[k, 4], cand[k, 5] = hi, sign, slack
        val, lo, mid, hi, sign, slack = o_val, o_lo, o_mid, o_hi, o_sign, o_slack
    if val + slack >= result:
        value, tau_r = _modal_refine(lo, mid, hi, sign, duration, lam, coef_bump, coef_free,
                                     n_free)
        if value > result:
            result = value
            tau_new = tau_r
        return count, result, tau_new, 1
    return count, result, tau_new, 0


@njit(cache=True, nogil=True)
def _modal_max(omega, duration, lam, coef_bump, coef_free, n_free, free_window, max_samples):
    """Exact max |DTL| (unit amplitude) from the modal terms.

    Returns (value, tau of the peak, flags, samples, bound): ``bound`` >= max |DTL| over all
    time (equal to ``value`` when certified).

    Adaptive grid: the step is SAMPLES_PER_PERIOD per period of the fastest term that still
    matters (modulus >= NEGLIGIBLE_TERM times the maximum so far; moduli never grow), so a
    mode that has decayed no longer dictates the step. During the bump the grid lands on the
    bump end exactly. Sampling stops, certified, as soon as sum |term| (a bound on the rest of
    the phase, it never grows) and the bound on the free response are below the maximum; or
    at the free-response window, the sample budget or the refinement budget (flagged).
    Sampled peaks of |DTL| are screened by the parabola through their three samples: the
    true maximum in the bracket is at most 0.385 / 6 h^3 M3 above the parabola's (h the
    longer spacing, M3 = w^3 sum |term| bounds the third derivative); twice that is the
    slack. Peaks that may beat the running maximum are buffered (PEAK_CANDIDATES) and refined
    by Newton on the exact expression.
    """
    n_terms = n_free + 1  # the last term is the forced cosine (bump phase only)
    phasor = np.empty(5, dtype=np.complex128)
    step = np.empty(5, dtype=np.complex128)
    for k in range(n_terms):
        phasor[k] = coef_bump[k]
    free_amp = 0.0  # |DTL| after the bump never exceeds this
    for k in range(n_free):
        free_amp += abs(coef_free[k])
    sample_factor = 4.0 * (1.0 - math.cos(math.pi / SAMPLES_PER_PERIOD))
    cand = np.empty((PEAK_CANDIDATES, 6))
    count = 0
    result = 0.0
    tau_result = 0.0
    phase = 0  # 0 on the bump, 1 after it
    tau = 0.0
    phase_start = 0.0
    w_grid = -1.0
    dt = 0.0
    regrid = True
    y_prev2 = 0.0
    y_prev = 0.0  # DTL at tau = 0: at rest
    t_prev2 = 0.0
    t_prev = 0.0
    amp_prev2 = 0.0
    amp_prev = 0.0
    w_prev2 = 0.0
    w_prev = 0.0
    samples = 0
    refinements = 0
    flags = FLAG_CAPPED
    stop_after = False
    amp = 0.0
    result_bound = 0.0
    while True:
        if regrid or (samples & 7) == 0:
            w_min = 2.0 * math.pi / (duration if phase == 0 else free_window)
            w_new = _active_omega(lam, phasor, n_terms, NEGLIGIBLE_TERM * result, w_min)
            if regrid or w_new < w_grid:
                w_grid = w_new
                dt = 2.0 * math.pi / (SAMPLES_PER_PERIOD * w_grid)
                coef = coef_bump if phase == 0 else coef_free
                for k in range(n_terms):  # restart the phasors exactly (no drift)
                    phasor[k] = coef[k] * np.exp(lam[k] * (tau - phase_start))
                    step[k] = np.exp(lam[k] * dt)
                regrid = False
        samples += 1
        if phase == 0 and tau + dt >= duration * (1.0 - 1e-13):
            # the bump end: the free response starts from the exact bump-end amplitudes
            tau = duration
            phase = 1
            phase_start = duration
            n_terms = n_free
            for k in range(n_free):
                phasor[k] = coef_free[k]
            regrid = True
        else:
            tau += dt
            for k in range(n_terms):
                phasor[k] *= step[k]
        y = 0.0
        amp = 0.0  # sum |term| (each |.| bounded by |re| + |im|: cheap, and an upper bound)
        for k in range(n_terms):
            z = phasor[k]
            y += z.real
            amp += abs(z.real) + abs(z.imag)
        ay = abs(y)
        if ay > result:
            result = ay
            tau_result = tau
        a_prev = abs(y_prev)
        if a_prev > abs(y_prev2) and a_prev >= ay:  # sampled peak at t_prev
            sign = 1.0 if y_prev >= 0.0 else -1.0
            if sign * y_prev2 > 0.0 and sign * y > 0.0:  # no sign change: |DTL| is smooth
                val, t_v = _parabola_max(t_prev2, sign * y_prev2, t_prev, a_prev, tau, ay)
                h = max(t_prev - t_prev2, tau - t_prev)
                wh = max(w_prev2, w_prev, w_grid) * h
                a_max = max(amp_prev2, amp_prev, amp)
                slack = 2.0 * (0.385 / 6.0) * wh * wh * wh * a_max + 1e-12 * val
            else:
                val, t_v = a_prev, t_prev
                slack = sample_factor * max(amp_prev2, amp_prev, amp) + 1e-3 * a_prev
            if val + slack >= result:
                if refinements >= MAX_REFINEMENTS:
                    result_bound = val + slack
                    flags = FLAG_CAPPED | FLAG_TRUNCATED
                    break
                count, result, tau_r, n_ref = _keep_candidate(
                    cand, count, val, t_prev2, t_v, tau, sign, slack, result, duration, lam,
                    coef_bump, coef_free, n_free)
                refinements += n_ref
                if tau_r >= 0.0:
                    tau_result = tau_r
        y_prev2, t_prev2, amp_prev2, w_prev2 = y_prev, t_prev, amp_prev, w_prev
        y_prev, t_prev, amp_prev, w_prev = y, tau, amp, w_grid
        if stop_after:
            flags = 0
            break
        if (samples & 7) == 0:
            amp_exact = 0.0  # the exact sum |term|, sharper than amp for the stop test
            for k in range(n_terms):
                amp_exact += abs(phasor[k])
            if amp_exact < result and (phase == 1 or free_amp < result):
                # the rest of this phase (and the free response) cannot exceed the maximum
                stop_after = True  # one more sample completes the last peak test
            elif phase == 1 and tau - duration >= free_window:
                break
        if samples >= max_samples:
            flags = FLAG_CAPPED | FLAG_TRUNCATED
            break
    for c in range(count):
        if cand[c, 0] + cand[c, 5] >= result:
            if refinements >= MAX_REFINEMENTS + PEAK_CANDIDATES:
                result_bound = max(result_bound, cand[c, 0] + cand[c, 5])
                flags = FLAG_CAPPED | FLAG_TRUNCATED
                continue
            value, tau_r = _modal_refine(cand[c, 1], cand[c, 2], cand[c, 3], cand[c, 4],
                                         duration, lam, coef_bump, coef_free, n_free)
            refinements += 1
            if value > result:
                result = value
                tau_result = tau_r
    bound = max(result, result_bound)
    if flags != 0:
        bound = max(bound, amp)  # what is left of this phase never exceeds sum |term|
        if phase == 0:
            bound = max(bound, free_amp)
    return result, tau_result, flags, samples, bound


# ----------------------------------------------------------------------------- state-space path


@njit(cache=True, nogil=True)
def _matmul(a, b):
    """a @ b for small dense matrices (plain loops: no BLAS binding to compile)."""
    n, m, p = a.shape[0], a.shape[1], b.shape[1]
    out = np.zeros((n, p))
    for i in range(n):
        for k in range(m):
            aik = a[i, k]
            if aik != 0.0:
                for j in range(p):
                    out[i, j] += aik * b[k, j]
    return out


@njit(cache=True, nogil=True)
def _matvec(a, x, out):
    """out = a @ x for a small dense matrix (out must not alias x)."""
    for i in range(a.shape[0]):
        acc = 0.0
        for j in range(a.shape[1]):
            acc += a[i, j] * x[j]
        out[i] = acc
    return out


@njit(cache=True, nogil=True)
def _expm(m):
    """Matrix exponential by scaling and squaring with a Taylor series (small dense matrices)."""
    n = m.shape[0]
    norm = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += abs(m[i, j])
        norm = max(norm, row)
    squarings = 0
    if norm > 0.5:
        squarings = int(math.ceil(math.log2(norm / 0.5)))
    scaled = m / (2.0 ** squarings)
    result = np.eye(n)
    term = np.eye(n)
    for k in range(1, 20):
        term = _matmul(term, scaled) / k
        result = result + term
    for _ in range(squarings):
        result = _matmul(result, result)
    return result


@njit(cache=True, nogil=True)
def _augmented_matrix(kt, ks, cs, mb, mw, omega):
    """7x7 generator: [xb, xw, vb, vw, g1 = 1, g2 = cos(w tau), g3 = sin(w tau)], x_r = g1 - g2."""
    m = np.zeros((7, 7))
    m[0, 2] = 1.0
    m[1, 3] = 1.0
    m[2, 0] = -ks / mb
    m[2, 1] = ks / mb
    m[2, 2] = -cs / mb
    m[2, 3] = cs / mb
    m[3, 0] = ks / mw
    m[3, 1] = -(ks + kt) / mw
    m[3, 2] = cs / mw
    m[3, 3] = -cs / mw
    m[3, 4] = kt / mw
    m[3, 5] = -kt / mw
    m[5, 6] = -omega
    m[6, 5] = omega
    return m


@njit(cache=True, nogil=True)
def _state_dtl(kt, x):
    """DTL = kt (xw - xr) of the augmented state, x_r = g1 - g2."""
    return kt * (x[1] - (x[4] - x[5]))


@njit(cache=True, nogil=True)
def _state_propagate(gen, x, tau_from, tau_to, duration):
    """Exact state at tau_to >= tau_from from the state x at tau_from.

    The road input (the generator states 4..6) is switched off from the bump end on.
    """
    y = x.copy()
    if tau_from >= duration:
        y[4] = 0.0
        y[5] = 0.0
        y[6] = 0.0
    elif tau_to > duration:
        y = _matvec(_expm(gen * (duration - tau_from)), x, np.empty(7))
        y[4] = 0.0
        y[5] = 0.0
        y[6] = 0.0
        tau_from = duration
    if tau_to > tau_from:
        y = _matvec(_expm(gen * (tau_to - tau_from)), y, np.empty(7))
    return y


@njit(cache=True, nogil=True)
def _state_derivatives(kt, gen, omega, x):
    """(DTL, dDTL/dtau, d2DTL/dtau2) from the augmented state x."""
    dx = _matvec(gen, x, np.empty(7))
    # x_r = g1 - g2, x_r' = w g3, x_r'' = w^2 g2
    y0 = kt * (x[1] - x[4] + x[5])
    y1 = kt * (x[3] - omega * x[6])
    y2 = kt * (dx[3] - omega * omega * x[5])
    return y0, y1, y2


@njit(cache=True, nogil=True)
def _state_refine(kt, gen, omega, duration, x_lo, lo, mid, hi, sign):
    """Local maximum of sign * DTL in [lo, hi] from the exact state x_lo at lo."""
    x_hi = _state_propagate(gen, x_lo, lo, hi, duration)
    _, d_lo, _ = _state_derivatives(kt, gen, omega, x_lo)
    _, d_hi, _ = _state_derivatives(kt, gen, omega, x_hi)
    d_lo *= sign
    d_hi *= sign
    xtol = 1e-12 * (hi - lo) + 1e-15
    if not (d_lo > 0.0 and d_hi < 0.0):
        best = -np.inf
        tau_best = mid
        for i in range(65):  # dense scan of the bracket, the rare odd case
            tau = lo + (hi - lo) * i / 64.0
            xv = _state_propagate(gen, x_lo, lo, tau, duration)
            val = sign * _state_derivatives(kt, gen, omega, xv)[0]
            if val > best:
                best = val
                tau_best = tau
        return best, tau_best
    t = mid
    y = 0.0
    for _ in range(60):
        xv = _state_propagate(gen, x_lo, lo, t, duration)
        y, d, dd = _state_derivatives(kt, gen, omega, xv)
        d *= sign
        dd *= sign
        if d > 0.0:
            lo_new = t
            hi_new = hi
        else:
            lo_new = lo
            hi_new = t
        if dd < 0.0:
            t_new = t - d / dd
        else:
            t_new = 0.5 * (lo_new + hi_new)
        if not (lo_new < t_new < hi_new):
            t_new = 0.5 * (lo_new + hi_new)
        if lo_new != lo:
            x_lo = xv
            lo = lo_new
        hi = hi_new
        step = abs(t_new - t)
        t = t_new
        if step <= xtol or hi - lo <= xtol:
            break
    xv = _state_propagate(gen, x_lo, lo, t, duration)
    return sign * _state_derivatives(kt, gen, omega, xv)[0], t


@njit(cache=True, nogil=True)
def _state_space_max(kt, ks, cs, mb, mw, omega, duration, omega_ref, omega_free, free_window,
                     max_samples):
    """Exact max |DTL| (unit amplitude) by exact discretisation.

    Returns (value, tau, flags, samples, bound) as ``_modal_max``. The grid is uniform on the
    bump (SAMPLES_PER_PERIOD per period of ``omega_ref``, landing on the bump end) and after
    it (per period of ``omega_free``, the fastest mode). After the bump, |DTL| = kt |xw| <=
    sqrt(2 kt E) with E the mechanical energy, non-increasing for cs >= 0: sampling stops
    once that is below the maximum, or at the window / the sample budget (flagged). Each
    candidate keeps the exact state at the start of its bracket, from which the refinement
    propagates.
    """
    gen = _augmented_matrix(kt, ks, cs, mb, mw, omega)
    dt, n_bump = _grid_step(omega_ref, duration)
    margin = _refine_margin(max(omega_ref, omega_free), dt)
    phi = _expm(gen * dt)
    x = np.zeros(7)
    x[4] = 1.0  # g1 = 1
    x[5] = 1.0  # g2 = cos(0)
    x_next = np.empty(7)
    cand = np.empty((PEAK_CANDIDATES, 5))  # value, lo, mid, hi, sign
    cand_state = np.empty((PEAK_CANDIDATES, 7))
    history = np.zeros((3, 7))  # states at samples j - 2, j - 1, j (ring)
    times = np.zeros(3)
    count = 0
    best = 0.0
    result = 0.0
    tau_result = 0.0
    y_prev2 = 0.0
    y_prev = 0.0
    s_prev = 1.0
    tau = 0.0
    stop_after = -1
    truncated = False
    energy_bound = math.inf
    j = 0
    while True:
        j += 1
        _matvec(phi, x, x_next)
        x, x_next = x_next, x
        tau = duration if j == n_bump else tau + dt
        if j == n_bump:  # road input off from the bump end on; the free grid from here
            x[4] = 0.0
            x[5] = 0.0
            x[6] = 0.0
            dt = 2.0 * math.pi / (SAMPLES_PER_PERIOD * omega_free)
            phi = _expm(gen * dt)
        history[j % 3, :] = x
        times[j % 3] = tau
        y = _state_dtl(kt, x)
        ay = abs(y)
        if ay > best:
            best = ay
            if ay > result:
                result = ay
                tau_result = tau
        if y_prev > y_prev2 and y_prev >= ay:  # sampled peak at j - 1, bracket from j - 2
            before = history[(j - 2) % 3]
            lo, mid = times[(j - 2) % 3], times[(j - 1) % 3]
            refine = False
            r_state = before
            r_lo, r_mid, r_hi, r_sign = lo, mid, tau, s_prev
            if count < PEAK_CANDIDATES:
                cand[count, 0], cand[count, 1], cand[count, 2] = y_prev, lo, mid
                cand[count, 3], cand[count, 4] = tau, s_prev
                cand_state[count, :] = before
                count += 1
            else:
                k = _weakest_candidate(cand[:, 0], count)
                if y_prev > cand[k, 0]:  # the weakest kept peak leaves the buffer
                    if cand[k, 0] >= best * (1.0 - margin):
                        refine = True
                        r_state = cand_state[k].copy()
                        r_lo, r_mid, r_hi, r_sign = cand[k, 1], cand[k, 2], cand[k, 3], cand[k, 4]
                    cand[k, 0], cand[k, 1], cand[k, 2] = y_prev, lo, mid
                    cand[k, 3], cand[k, 4] = tau, s_prev
                    cand_state[k, :] = before
                elif y_prev >= best * (1.0 - margin):  # the new peak is not kept: refine now
                    refine = True
                    r_state = before.copy()
            if refine:
                value, tau_r = _state_refine(kt, gen, omega, duration, r_state, r_lo, r_mid,
                                             r_hi, r_sign)
                if value > result:
                    result = value
                    tau_result = tau_r
        y_prev2 = y_prev
        y_prev = ay
        s_prev = 1.0 if y >= 0.0 else -1.0
        if j == stop_after:
            break
        if j > n_bump and stop_after < 0 and (j & 7) == 0:
            # |DTL| = kt |xw| <= sqrt(2 kt E), E the mechanical energy, non-increasing
            energy = 0.5 * (mb * x[2] * x[2] + mw * x[3] * x[3]
                            + ks * (x[0] - x[1]) ** 2 + kt * x[1] * x[1])
            energy_bound = math.sqrt(2.0 * kt * energy)
            if energy_bound < best:
                stop_after = j + 1
            elif tau - duration >= free_window:
                break
        if j >= max_samples:
            truncated = True
            break
    for c in range(count):
        if cand[c, 0] >= best * (1.0 - margin):
            value, tau_r = _state_refine(kt, gen, omega, duration, cand_state[c].copy(),
                                         cand[c, 1], cand[c, 2], cand[c, 3], cand[c, 4])
            if value > result:
                result = value
                tau_result = tau_r
    flags = FLAG_STATE_SPACE
    bound = result
    if stop_after < 0 or j < stop_after:
        flags |= FLAG_CAPPED
        bound = max(result, energy_bound) if j > n_bump else math.inf
        if truncated:
            flags |= FLAG_TRUNCATED
    return result, tau_result, flags, j, bound


# ----------------------------------------------------------------------------- per design, batch


@njit(cache=True, nogil=True)
def _free_window(roots):
    """Seconds the free response is followed at most: FREE_RESPONSE_CAP, or
    FREE_RESPONSE_PERIODS periods of the slowest mode if longer."""
    slowest = math.inf
    for i in range(4):
        slowest = min(slowest, abs(roots[i]))
    if not slowest > 0.0:
        return FREE_RESPONSE_CAP
    return max(FREE_RESPONSE_CAP, FREE_RESPONSE_PERIODS * 2.0 * math.pi / slowest)


@njit(cache=True, nogil=True)
def _max_abs_dtl_one(kt, ks, cs, mb, mw, omega, duration, method):
    """Unit-amplitude max |DTL| of one design: (value N/m, tau of the peak s, flags, samples,
    bound N/m)."""
    roots = np.empty(4, dtype=np.complex128)
    flags = _poles(kt, ks, cs, mb, mw, roots)
    free_window = _free_window(roots)
    omega_ref = omega
    omega_free = 0.0
    omega_all = 0.0
    for i in range(4):
        omega_all = max(omega_all, abs(roots[i]))
        if roots[i].imag != 0.0:
            omega_ref = max(omega_ref, abs(roots[i]))
            omega_free = max(omega_free, abs(roots[i]))
    if omega_free == 0.0:
        omega_free = omega_all
    modal = method == _METHOD_AUTO and (flags & FLAG_ROOTS_FAILED) == 0
    if modal and _modal_sum_is_well_conditioned(roots, omega):
        lam = np.empty(5, dtype=np.complex128)
        coef_bump = np.empty(5, dtype=np.complex128)
        coef_free = np.empty(5, dtype=np.complex128)
        n_free, ok = _modal_terms(kt, ks, cs, mb, mw, omega, duration, roots, lam,
                                  coef_bump, coef_free)
        if ok:
            value, tau, f, samples, bound = _modal_max(omega, duration, lam, coef_bump,
                                                       coef_free, n_free, free_window,
                                                       MAX_SAMPLES)
            return value, tau, flags | f, samples, bound
    value, tau, f, samples, bound = _state_space_max(kt, ks, cs, mb, mw, omega, duration,
                                                     omega_ref, omega_free, free_window,
                                                     MAX_STATE_SPACE_SAMPLES)
    return value, tau, flags | f, samples, bound


@njit(cache=True, nogil=True)
def _max_abs_dtl_batch(designs, amplitude, duration, mb, mw, method, value, tau, flags,
                       samples, bound):
    """All rows of ``designs`` on the calling thread, without the GIL."""
    omega = 2.0 * math.pi / duration
    for i in range(designs.shape[0]):
        v, t, f, n, b = _max_abs_dtl_one(designs[i, 0], designs[i, 1], designs[i, 2], mb, mw,
                                         omega, duration, method)
        value[i] = amplitude * v
        tau[i] = t
        flags[i] = f
        samples[i] = n
        bound[i] = amplitude * b


def _run_batch(designs, amplitude, duration, mb, mw, method, value, tau, flags, samples, bound):
    """Split large batches over ``numba.get_num_threads()`` threads (the kernel drops the GIL)."""
    n = designs.shape[0]
    workers = min(numba.get_num_threads(), max(1, n // (PARALLEL_MIN_DESIGNS // 2)))
    if workers <= 1:
        _max_abs_dtl_batch(designs, amplitude, duration, mb, mw, method, value, tau, flags,
                           samples, bound)
        return
    edges = np.linspace(0, n, workers + 1).astype(np.int64)

    def chunk(k):
        lo, hi = edges[k], edges[k + 1]
        _max_abs_dtl_batch(designs[lo:hi], amplitude, duration, mb, mw, method, value[lo:hi],
                           tau[lo:hi], flags[lo:hi], samples[lo:hi], bound[lo:hi])

    threads = [threading.Thread(target=chunk, args=(k,)) for k in range(1, workers)]
    for thread in threads:
        thread.start()
    chunk(0)
    for thread in threads:
        thread.join()


# ----------------------------------------------------------------------------- public API


@dataclass(frozen=True)
class ObjectiveDetails:
    """Per-design details of ``max_abs_dtl``.

    value: (N,) max |DTL| in N. peak_time: (N,) time of that peak in s (absolute, same clock as
    ``bump.start``). certified: (N,) bool, ``value`` is proven to be the maximum over all time
    (the free response was shown to stay below it). capped: (N,) bool, the opposite: the
    response had not provably decayed below the maximum within the window (``FREE_RESPONSE_CAP``
    s, or ``FREE_RESPONSE_PERIODS`` periods of the slowest mode if longer; undamped designs)
    or within the sample budget; ``value`` is then the maximum over what was followed (a lower
    bound) and ``bound`` an upper bound on all time (inf if none is known). truncated: (N,)
    bool, stopped by the sample budget (``MAX_SAMPLES``; a subset of ``capped``).
    state_space: (N,) bool, the exact-discretisation path was used (near-repeated poles or a
    pole on the bump frequency). samples: (N,) int, grid samples the design took (at most
    ``MAX_SAMPLES``). bound: (N,) N, >= the true maximum; equal to ``value`` when certified.
    """

    value: np.ndarray
    peak_time: np.ndarray
    capped: np.ndarray
    state_space: np.ndarray
    certified: np.ndarray
    truncated: np.ndarray
    samples: np.ndarray
    bound: np.ndarray


def _validated_designs(designs) -> np.ndarray:
    """designs as a C-contiguous float64 (N, 3) array; ValueError naming column, row and range.

    Each column must lie in its admissible range (``model.limits``: the same ranges as
    ``QuarterCar``'s params).
    """
    arr = np.ascontiguousarray(designs, dtype=np.float64)
    if arr.ndim == 1 and arr.shape == (3,):
        raise ValueError("designs must be an (N, 3) array of [kt, ks, cs] rows; got shape (3,), "
                         "use designs[None, :] for one design")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"designs must be an (N, 3) array of [kt, ks, cs] rows; "
                         f"got shape {arr.shape}")
    for col, name in enumerate(DESIGN_NAMES):
        limit = _DESIGN_LIMITS[name]
        column = arr[:, col]
        with np.errstate(invalid="ignore"):
            bad = np.flatnonzero(~((column >= limit.lo) & (column <= limit.hi)))
        if bad.size:
            row = int(bad[0])
            kind = "must be finite" if not np.isfinite(column[row]) else "is out of range"
            raise ValueError(f"{name} (column {col}) {kind}: row {row}: "
                             f"{limit.message(name, column[row])}")
    return arr


def _bump_parameters(bump) -> tuple[float, float]:
    """(half_height m, duration s) read by duck typing from a Bump-like object, each checked
    against its admissible range (``model.limits``, as ``Bump``'s params)."""
    a = BUMP_HALF_HEIGHT.check("bump.half_height", bump.half_height)
    length = BUMP_LENGTH.check("bump.length", bump.length)
    speed = BUMP_SPEED.check("bump.speed", bump.speed)
    BUMP_START.check("bump.start", bump.start)
    return a, length / speed


def max_abs_dtl_details(designs, bump, mb: float = 4450.0, mw: float = 550.0) -> ObjectiveDetails:
    """``max_abs_dtl`` with the peak time, certification, sample count and bound of every design."""
    arr = _validated_designs(designs)
    mb = MASS.check("mb", mb)
    mw = MASS.check("mw", mw)
    a, duration = _bump_parameters(bump)
    n = arr.shape[0]
    value = np.empty(n)
    tau = np.empty(n)
    flags = np.empty(n, dtype=np.int64)
    samples = np.empty(n, dtype=np.int64)
    bound = np.empty(n)
    if n:
        _run_batch(arr, a, duration, mb, mw, _METHOD_AUTO, value, tau, flags, samples, bound)
    capped = (flags & FLAG_CAPPED) != 0
    return ObjectiveDetails(
        value=value,
        peak_time=tau + float(bump.start),
        capped=capped,
        state_space=(flags & FLAG_STATE_SPACE) != 0,
        certified=~capped,
        truncated=(flags & FLAG_TRUNCATED) != 0,
        samples=samples,
        bound=bound,
    )


def max_abs_dtl(designs, bump, mb: float = 4450.0, mw: float = 550.0) -> np.ndarray:
    """Exact max |dynamic tyre load| (N) over the whole bump response, for a batch of designs.

    designs: (N, 3) array of rows [kt (N/m), ks (N/m), cs (N s/m)], each inside its admissible
    range (``model.limits``: kt 1e4..1e9 N/m, ks 1e3..1e9 N/m, cs 0..1e7 N s/m).
    bump: a ``model.road.Bump`` (any object with ``half_height`` a m, ``length`` d m,
    ``speed`` V m/s and ``start`` t0 s, in the ranges of ``Bump``'s params). mb, mw: body and
    wheel mass (kg, 10..1e5). Returns an (N,) float64 array: max over t of |kt (x_w - x_r)| in
    N, before, during and after the bump. Every design costs at most ``MAX_SAMPLES`` grid
    samples; one that cannot be certified within them or within the free-response window
    (undamped designs, cs = 0, are followed ``FREE_RESPONSE_CAP`` s after the bump end) returns
    the maximum over what was followed and is flagged in ``max_abs_dtl_details``
    (``certified`` False, with an upper ``bound``). Raises ValueError naming the bad column,
    row and range.
    """
    return max_abs_dtl_details(designs, bump, mb=mb, mw=mw).value
