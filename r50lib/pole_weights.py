r"""Weights from poles (one concept: the LQR weights and the gains that target closed-loop
poles, and the flights that compare them).

Section 5 of the paper proposes deriving the weights of eq. (44) "by pole placement in
conjunction with optimal control" instead of choosing them by hand. Two routes are
offered here, each beside the paper's own weights:

- a **prescribed degree of stability**, every closed-loop pole left of ``-alpha``: the
  shifted ARE of :func:`r50lib.tracking.design` (``alpha=...``);
- **weights from assigned poles** (:func:`inverse_lqr`, :func:`weights_from_poles`): given
  target closed-loop poles, the diagonal ``Q`` and ``R`` whose LQR gain comes nearest to
  placing them, compared with the gain that places them exactly (:func:`placed`, by
  ``control.place``) in :func:`compare`, with their stability margins at the plant input
  (:mod:`r50lib.margins`).

The inverse problem
-------------------
Kalman's inverse problem asks for which ``Q`` a given gain is optimal; a pole-placement
gain generally is optimal for none (an LQR gain obeys the return-difference inequality,
which gives it its margins; an arbitrary gain does not), and with ``Q`` restricted to a
diagonal not every set of poles is reachable. So the formulation here is a nearest-point
problem in the poles::

    minimize over theta   sum_j d_j(theta)^2 + rho^2 |theta - theta_0|^2,

- ``theta`` = the base-10 logarithms of the diagonal of ``Q`` and of ``R`` except its
  first entry: a logarithm keeps ``Q >= 0`` and ``R > 0`` without constraints and treats
  each decade alike, and ``R_11`` stays at its starting value because the gain of
  ``(c Q, c R)`` is that of ``(Q, R)``;
- ``p(theta)`` = the LQR closed-loop poles: the ``n`` left-half-plane eigenvalues of the
  Hamiltonian matrix ``[[A, -B R^-1 B'], [-Q, -A']]`` (the matrix of eqs. 31-32 whose
  stable invariant subspace gives ``P``), no ARE solved inside the loop;
- ``sigma`` = the assignment of targets to poles that minimizes the summed relative
  distance (:func:`scipy.optimize.linear_sum_assignment`), redone at every iterate: the
  order of eigenvalues means nothing, and fewer targets than states leaves the other poles
  free;
- ``d_j`` = for a real target the relative distance ``(p_sigma(j) - t_j) / |t_j|``; for
  a conjugate pair ``t, t*`` the relative misfit of its quadratic factor
  ``s^2 - (t + t*) s + |t|^2``, i.e. of the sum (over ``|t|``) and the product (over
  ``|t|^2``) of the two poles matched to it: these are smooth where an LQR pair splits
  into two real poles, while the poles themselves are not (their derivatives are
  infinite there, and a fit that meets such a split creeps without converging);
- distances relative to ``|t_j|``: the R-50's poles span 1 to 60 1/s, and an absolute
  distance would let the fastest decide;
- solved by :func:`scipy.optimize.least_squares` (trust region, bounds
  :data:`r50lib.tracking.WEIGHT_RANGE` on every weight) with the exact Jacobian of the
  poles (first-order eigenvalue perturbation, ``dlambda = y^H dH x / y^H x`` with the left
  and right eigenvectors of the Hamiltonian), from the starting weights given (default
  ``Q = I``, ``R = I``); further starts, if asked, are drawn from a seeded generator, so
  the answer is deterministic.

Repeated real targets (or real targets closer together than the fit can resolve) are
still compared one by one, which is not smooth where two LQR poles meet: the fit may
then stop at its budget of evaluations (``converged`` is False) and its answer depends
on that budget. Give distinct targets. The answer is then checked as every design is:
the weights found are solved by :func:`r50lib.riccati.care` (or
:func:`r50lib.tracking.design`) and the distances are those of the checked design's
poles. A distance that stays large says the targets are
not reachable by any diagonal ``Q`` from that start; for the double integrator this is
known in closed form (Butterworth: damping below ``1/sqrt(2)`` cannot be reached).

The comparison
--------------
:func:`placed` wraps the gain of ``control.place`` (the Kautsky-Nichols / Tits-Yang
robust placement of scipy) as a :class:`PlacedDesign`, a :class:`r50lib.tracking.TrackingDesign`
whose ``K`` is the placed gain: the simulator, the paper's law on the truth model and the
margins read only ``A``, ``B``, ``K`` and ``eta`` of a design, so a placed gain flies
through the same code as the LQR designs. A placed gain has no weights of its own; its
``Q`` and ``R`` are the weights it is *judged* by (default the paper's Case 3 weights),
its ``P`` is the cost matrix of its own loop under them (a Lyapunov equation) and its
``riccati_residual`` says how far from optimal for them it is. :func:`compare` flies a
set of designs on the linear design model (unbounded: the inputs they ask for) and on
the quasi-nonlinear truth model (saturated by eq. 56, as the paper flies Case 3), and
tabulates their poles, input peaks and tracking errors, inertial frame.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg as sla
from scipy.optimize import least_squares, linear_sum_assignment

from . import margins, metrics, riccati, tracking
from ._validation import as_finite_array, as_finite_float, as_instance, as_system, as_weight
from .controller import paper_law
from .digits import number
from .flight import fly
from .frames import wrap_angle
from .model import INPUT_NAMES, STATE_NAMES, uncontrollable_modes
from .nonlinear import R50
from .simulation import simulate, spectral_radius
from .trajectories import Reference

__all__ = [
    "CONJUGATE_TOLERANCE",
    "PLACE_TOLERANCE",
    "COMPARE_COLUMNS",
    "LOST_DISTANCE",
    "check_poles",
    "lqr_poles",
    "match",
    "project",
    "InverseLQR",
    "inverse_lqr",
    "weights_from_poles",
    "PlacedDesign",
    "placed",
    "compare",
]

#: Relative gap (to the pole's modulus) within which two target poles are taken as a
#: conjugate pair, or as one repeated pole; they are then made exact pairs.
CONJUGATE_TOLERANCE = 1e-9
#: Largest relative distance between a pole placed by :func:`placed` and its target; a
#: placement that misses by more is refused.
PLACE_TOLERANCE = 1e-6
#: Columns of :func:`compare`: the design's slowest pole (its largest real part, 1/s),
#: fastest pole (the largest modulus, 1/s) and largest gain entry; on the linear design model
#: (unbounded) the input peaks (deg), the 3-D RMS position error (ft, inertial frame),
#: the largest heading ``|psi|`` (deg) and the spectral radius of the sampled loop; the
#: stability margins at the plant input of that sampled loop (the gain held over ``dt``,
#: :func:`r50lib.margins.at_input`), each the smallest over the four inputs; on the
#: truth model (saturated by eq. 56) the RMS and largest 3-D position error (ft,
#: inertial frame), the largest heading error (deg), the fraction of samples with an
#: input on its limit (these four NaN for a lost flight, :data:`LOST_DISTANCE`), whether
#: the flight stayed bounded and the time in s at which it was lost (NaN if never).
COMPARE_COLUMNS = (
    "slowest_pole", "fastest_pole", "max_gain",
    "linear_peak_lat_deg", "linear_peak_lon_deg", "linear_peak_ped_deg", "linear_peak_col_deg",
    "linear_rms_error_ft", "linear_max_heading_deg", "sampled_radius",
    "gm_down_db", "gm_up_db", "pm_deg", "disk_gm_db", "disk_pm_deg",
    "truth_rms_error_ft", "truth_max_error_ft", "truth_max_heading_deg",
    "truth_saturated_fraction", "truth_stable", "truth_lost_at_s",
)
#: A flight on the truth model more than this far (ft, 3-D, inertial) from its
#: reference point is lost: from then on where it goes is decided by the last bits of its
#: numbers (another CPU or BLAS kernel flies other loops), so :func:`compare` gives the
#: time it was lost and no error measures for it.
LOST_DISTANCE = 100.0


def check_poles(poles, n: int, name: str = "poles", *, exactly: bool = False) -> np.ndarray:
    """Target poles as a complex array, or ValueError naming ``name``, before any work.

    Parameters
    ----------
    poles : array_like
        Real or complex, finite, each with a negative real part (the open left
        half-plane), complex ones in conjugate pairs (to :data:`CONJUGATE_TOLERANCE`,
        then made exact).
    n : int
        States of the system: at most ``n`` poles (exactly ``n`` with ``exactly``).
    name : str
        The argument, in the messages.
    exactly : bool
        Require ``n`` poles (a placement moves every pole).

    Returns
    -------
    (k,) numpy.ndarray of complex
        Sorted by real part (slowest first), then imaginary part.

    Examples
    --------
    >>> check_poles([-1 + 2j, -1 - 2j, -3], 3).tolist()
    [(-1-2j), (-1+2j), (-3+0j)]
    >>> check_poles([-1 + 2j, -3], 3)
    Traceback (most recent call last):
    ...
    ValueError: poles must come in conjugate pairs: (-1+2j) has no partner (-1-2j)
    """
    try:
        arr = np.asarray(poles, dtype=complex)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of real or complex numbers") from None
    arr = np.atleast_1d(arr)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-dimensional array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    if arr.size > n:
        raise ValueError(f"{name}: {arr.size} poles given for a system of {n} states; give at "
                         f"most {n}")
    if exactly and arr.size != n:
        raise ValueError(f"{name}: a placement moves all {n} poles; {arr.size} given")
    right = arr[arr.real >= 0]
    if right.size:
        raise ValueError(f"{name} must lie in the open left half-plane (real part < 0), got "
                         f"{_text(right[0])}")
    scale = np.abs(arr)
    tol = CONJUGATE_TOLERANCE * scale
    arr = np.where(np.abs(arr.imag) <= tol, arr.real + 0j, arr)
    upper, lower = arr[arr.imag > 0], arr[arr.imag < 0]
    # pair each pole above the axis with a distinct one below (an assignment, so repeated
    # pairs pair up one for one)
    if upper.size or lower.size:
        if upper.size != lower.size:
            lone = (upper if upper.size > lower.size else lower)
            partners = lower if upper.size > lower.size else upper
            alone = lone[np.argmax([np.min(np.abs(p.conjugate() - partners), initial=np.inf)
                                    for p in lone])]
            raise ValueError(f"{name} must come in conjugate pairs: {_text(alone)} has no "
                             f"partner {_text(alone.conjugate())}")
        gap = np.abs(upper[:, None].conjugate() - lower[None, :])
        rows, cols = linear_sum_assignment(gap)
        bad = gap[rows, cols] > CONJUGATE_TOLERANCE * np.abs(upper[rows])
        if bad.any():
            alone = upper[rows][bad][0]
            raise ValueError(f"{name} must come in conjugate pairs: {_text(alone)} has no "
                             f"partner {_text(alone.conjugate())}")
        mean = 0.5 * (upper[rows] + lower[cols].conjugate())
        arr = np.concatenate([arr[arr.imag == 0], mean, mean.conjugate()])
    return arr[np.lexsort((arr.imag, -arr.real))]


def _text(z: complex) -> str:
    z = complex(z)
    return f"{z.real:g}" if z.imag == 0 else f"({z.real:g}{z.imag:+g}j)"


def _hamiltonian(A, B, q, r):
    """``[[A, -B R^-1 B'], [-Q, -A']]`` for diagonal ``Q = diag(q)``, ``R = diag(r)``."""
    G = (B / r) @ B.T
    return np.block([[A, -G], [-np.diag(q), -A.T]])


def lqr_poles(A, B, Q, R) -> np.ndarray:
    """The LQR closed-loop poles from the Hamiltonian matrix, without solving eq. (32).

    The ``n`` eigenvalues of ``[[A, -B R^-1 B'], [-Q, -A']]`` with the smallest real
    parts: when ``(A, B)`` is stabilizable and ``(Q, A)`` detectable they are the poles
    of ``A - B K`` with ``K = R^-1 B' P`` (the stable invariant subspace of the
    Hamiltonian gives ``P``, :func:`r50lib.riccati.care_schur`). What
    :func:`inverse_lqr` evaluates at every iterate.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    Q : scalar, (n,) or (n, n) array_like
        Positive semi-definite.
    R : scalar, (m,) or (m, m) array_like
        Positive definite.

    Returns
    -------
    (n,) numpy.ndarray of complex
        Sorted by real part (slowest first), then imaginary part.

    Examples
    --------
    The double integrator with ``Q = I``, ``R = 1``: ``s^2 + sqrt(3) s + 1``:

    >>> np.round(lqr_poles([[0, 1], [0, 0]], [[0], [1]], 1, 1), 6).tolist()
    [(-0.866025-0.5j), (-0.866025+0.5j)]
    """
    A, B = as_system(A, B)
    n, m = B.shape
    Qm = as_weight(Q, n, "Q", definite=False)
    Rm = as_weight(R, m, "R", definite=True)
    H = np.block([[A, -B @ np.linalg.solve(Rm, B.T)], [-Qm, -A.T]])
    lam = np.linalg.eigvals(H)
    lam = lam[np.argsort(lam.real, kind="stable")][:n]
    return lam[np.lexsort((lam.imag, -lam.real))]


def match(poles, targets) -> tuple[np.ndarray, np.ndarray]:
    """Assign each target a distinct pole, minimizing the summed relative distance.

    Parameters
    ----------
    poles : (n,) array_like of complex
    targets : (k,) array_like of complex, ``k <= n``, none zero

    Returns
    -------
    matched : (k,) numpy.ndarray of complex
        The pole assigned to each target, in the order of ``targets``.
    distance : (k,) numpy.ndarray
        ``|matched - target| / |target|``.

    Examples
    --------
    >>> matched, distance = match([-1.0, -2.0, -10.0], [-9.0, -1.1])
    >>> matched.real.tolist(), np.round(distance, 3).tolist()
    ([-10.0, -1.0], [0.111, 0.091])
    """
    poles = np.asarray(poles, dtype=complex)
    targets = np.asarray(targets, dtype=complex)
    cost = np.abs(poles[:, None] - targets[None, :]) / np.abs(targets)[None, :]
    rows, cols = linear_sum_assignment(cost)
    order = np.argsort(cols)
    matched = poles[rows[order]]
    return matched, np.abs(matched - targets) / np.abs(targets)


def project(poles, *, min_damping: float = 0.0, min_frequency: float = 0.0,
            max_frequency: float = np.inf) -> np.ndarray:
    """Poles moved into a region of the s-plane: damping and natural frequency bounded.

    A way to write a specification as target poles: each pole keeps its natural
    frequency ``wn = |p|`` clipped to ``[min_frequency, max_frequency]`` and its damping
    ``zeta = -Re p / |p|`` raised to at least ``min_damping``; a real pole stays real.

    Parameters
    ----------
    poles : array_like
        As :func:`check_poles` accepts them (any number).
    min_damping : float
        In [0, 1].
    min_frequency, max_frequency : float
        In rad/s, ``0 <= min_frequency <= max_frequency``.

    Returns
    -------
    numpy.ndarray of complex
        In the order of :func:`check_poles`.

    Examples
    --------
    >>> project([-1 + 3j, -1 - 3j, -50], min_damping=0.6, max_frequency=30).round(3).tolist()
    [(-1.897-2.53j), (-1.897+2.53j), (-30+0j)]
    """
    arr = np.asarray(poles, dtype=complex).ravel()
    p = check_poles(arr, max(arr.size, 1), "poles")
    for value, label in ((min_damping, "min_damping"), (min_frequency, "min_frequency")):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{label} must be finite and >= 0, got {value!r}")
    if min_damping > 1:
        raise ValueError(f"min_damping must be in [0, 1], got {min_damping!r}")
    if not max_frequency >= min_frequency:
        raise ValueError(f"max_frequency must be >= min_frequency = {min_frequency:g}, got "
                         f"{max_frequency!r}")
    wn = np.clip(np.abs(p), min_frequency, max_frequency)
    zeta = np.maximum(-p.real / np.abs(p), min_damping)
    out = -zeta * wn + 1j * np.sign(p.imag) * wn * np.sqrt(np.clip(1 - zeta ** 2, 0.0, None))
    return out[np.lexsort((out.imag, -out.real))]


@dataclass(frozen=True)
class InverseLQR:
    """The diagonal weights whose LQR poles come nearest to targets (:func:`inverse_lqr`).

    Attributes
    ----------
    Q : (n, n) numpy.ndarray
        Diagonal state weight found.
    R : (m, m) numpy.ndarray
        Diagonal input weight found (its first entry is the starting one).
    poles : (n,) numpy.ndarray
        Closed-loop poles of the checked LQR design with ``Q`` and ``R``, slowest first.
    targets : (k,) numpy.ndarray
        The targets, as :func:`check_poles` returns them.
    matched : (k,) numpy.ndarray
        The pole assigned to each target (:func:`match`).
    distance : (k,) numpy.ndarray
        ``|matched - target| / |target|``.
    evaluations : int
        Pole evaluations the optimizer made (over all starts).
    starts : int
        Starting points tried.
    converged : bool
        Whether the fit stopped at its tolerances rather than at
        its budget of evaluations.
    """

    Q: np.ndarray
    R: np.ndarray
    poles: np.ndarray
    targets: np.ndarray
    matched: np.ndarray
    distance: np.ndarray
    evaluations: int
    starts: int
    converged: bool

    def __repr__(self) -> str:
        """One line: how many targets and how near the poles came.

        Examples
        --------
        >>> inverse_lqr([[0, 1], [0, 0]], [[0], [1]], [-1 + 1j, -1 - 1j], regularization=0)
        InverseLQR(2 targets, 2 states; largest relative distance < 1e-06)
        """
        worst = self.max_distance
        shown = "< 1e-06" if worst < 1e-6 else number(worst)
        return (f"InverseLQR({self.targets.size} targets, {self.poles.size} states; largest "
                f"relative distance {shown})")

    @property
    def max_distance(self) -> float:
        """The largest relative distance of a target to its pole."""
        return float(self.distance.max())

    @property
    def rms_distance(self) -> float:
        """The root mean square of the relative distances."""
        return float(np.sqrt(np.mean(self.distance ** 2)))

    def to_frame(self) -> pd.DataFrame:
        """One row per target: the target, its pole (1/s) and their relative distance."""
        return pd.DataFrame({"target_real": self.targets.real, "target_imag": self.targets.imag,
                             "pole_real": self.matched.real, "pole_imag": self.matched.imag,
                             "relative_distance": self.distance},
                            index=pd.RangeIndex(self.targets.size, name="target"))


def _start_weights(value, size: int, name: str) -> np.ndarray:
    """The diagonal of a starting weight (scalar, vector or diagonal matrix), > 0."""
    arr = as_finite_array(value, name)
    if arr.ndim == 2:
        if arr.shape != (size, size) or np.any(arr != np.diag(np.diag(arr))):
            raise ValueError(f"{name} must be a scalar, {size} values or a diagonal {size}x{size} "
                             f"matrix")
        arr = np.diag(arr)
    arr = np.broadcast_to(arr, (size,)) if arr.ndim == 0 else arr
    if arr.shape != (size,):
        raise ValueError(f"{name} must be a scalar, {size} values or a diagonal {size}x{size} "
                         f"matrix, got shape {arr.shape}")
    low, high = tracking.WEIGHT_RANGE
    if np.any(arr < low) or np.any(arr > high):
        raise ValueError(f"{name} must have every diagonal entry in [{low:g}, {high:g}] (a "
                         f"logarithm is fitted), got {arr.min():g} to {arr.max():g}")
    return np.array(arr, dtype=float)


def _fit(A, B, targets, q0, r0, free_R, max_evaluations, regularization, prior):
    """One least-squares fit from ``(q0, r0)``, pulled towards the log-weights ``prior``;
    returns ``(q, r, cost, evaluations, converged)``."""
    n, m = B.shape
    scale = np.abs(targets)
    ln10 = np.log(10.0)
    free = np.arange(1, m) if free_R else np.arange(0)
    low, high = np.log10(tracking.WEIGHT_RANGE)

    def weights(theta):
        q = 10.0 ** theta[:n]
        r = r0.copy()
        r[free] = 10.0 ** theta[n:]
        return q, r

    cache = {}

    def evaluate(theta):
        key = theta.tobytes()
        if key not in cache:
            q, r = weights(theta)
            H = _hamiltonian(A, B, q, r)
            lam, yl, xr = sla.eig(H, left=True, right=True)
            keep = np.argsort(lam.real, kind="stable")[:n]
            cost = np.abs(lam[keep][:, None] - targets[None, :]) / scale[None, :]
            rows, cols = linear_sum_assignment(cost)
            order = np.argsort(cols)
            chosen = keep[rows[order]]
            cache.clear()
            cache[key] = (q, r, lam[chosen], yl[:, chosen], xr[:, chosen])
        return cache[key]

    # A conjugate pair of targets is compared through its quadratic factor
    # s^2 - (t + t*) s + |t|^2: the sum and the product of the two poles matched to it are
    # smooth where an LQR pair splits into two real poles (the poles themselves are not).
    single = np.flatnonzero(targets.imag == 0)
    up = np.flatnonzero(targets.imag > 0)
    down = np.array([np.flatnonzero(targets == t.conjugate())[0] for t in targets[up]],
                    dtype=int)
    up_scale = scale[up]

    def residuals(theta):
        _, _, lam, _, _ = evaluate(theta)
        e = (lam[single] - targets[single]) / scale[single]
        a, b = lam[up], lam[down]
        total = (a + b - 2.0 * targets[up].real) / up_scale
        product = (a * b - up_scale ** 2) / up_scale ** 2
        return np.concatenate([e.real, e.imag, total.real, total.imag, product.real,
                               product.imag, regularization * (theta - prior)])

    def jacobian(theta):
        q, r, lam, y, x = evaluate(theta)
        denom = np.sum(y.conj() * x, axis=0)                    # y^H x per eigenvalue
        # dH/dlog10(q_i) = -q_i ln10 e_{n+i} e_i'
        dq = -(q * ln10)[:, None] * (y[n:].conj() * x[:n])      # (n, k)
        cols = [dq]
        if free.size:
            # dH/dlog10(r_j) = (ln10 / r_j) [b_j b_j' in the top-right block]
            yb = B[:, free].T @ y[:n].conj()                    # (f, k)
            bx = B[:, free].T @ x[n:]
            cols.append((ln10 / r[free])[:, None] * yb * bx)
        d = np.vstack(cols).T / denom[:, None]                  # (k, p): dlambda/dtheta
        e = d[single] / scale[single, None]
        a, b = lam[up, None], lam[down, None]
        total = (d[up] + d[down]) / up_scale[:, None]
        product = (b * d[up] + a * d[down]) / up_scale[:, None] ** 2
        return np.vstack([e.real, e.imag, total.real, total.imag, product.real, product.imag,
                          regularization * np.eye(theta.size)])

    theta0 = np.clip(np.concatenate([np.log10(q0), np.log10(r0[free])]), low, high)
    sol = least_squares(residuals, theta0, jac=jacobian, bounds=(low, high), method="trf",
                        x_scale=1.0, max_nfev=max_evaluations, xtol=1e-12, ftol=1e-12,
                        gtol=1e-12)
    q, r = weights(sol.x)
    return q, r, float(np.sum(sol.fun ** 2)), int(sol.nfev), sol.status > 0


def inverse_lqr(A, B, poles, *, Q=1.0, R=1.0, free_R: bool = True, regularization=1e-3,
                starts: int = 1, seed: int = 0, max_evaluations: int = 2000) -> InverseLQR:
    """The diagonal ``Q`` (and ``R``) whose LQR poles come nearest to target poles.

    The formulation is the module's (log-diagonal weights, poles from the Hamiltonian,
    matched by an assignment, relative distances, least squares with the exact
    Jacobian); the answer is checked by :func:`r50lib.riccati.care`.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
        ``(A, B)`` stabilizable.
    poles : array_like
        The targets, at most ``n`` (:func:`check_poles`); with fewer, the other poles
        are free.
    Q, R : scalar, (n,)/(m,) values or diagonal matrix, optional
        Starting weights, every entry in :data:`r50lib.tracking.WEIGHT_RANGE`; default
        ``I``. ``R[0, 0]`` is kept (it fixes the scale, which the gain ignores).
    free_R : bool
        Fit the other diagonal entries of ``R`` too (default); False keeps ``R``.
    regularization : float
        Weight ``rho >= 0`` of the term ``rho^2 |theta - theta_0|^2`` added to the
        distances, ``theta_0`` the logarithms of the starting ``Q`` and ``R``. Many
        weights move the poles hardly at all; without the term they drift along those
        flat directions towards the bounds of :data:`r50lib.tracking.WEIGHT_RANGE` and
        the fit creeps on for thousands of evaluations, its answer set by the budget.
        With it, of weights that come equally near the targets the fit keeps those
        nearest the start, in decades, and converges. The default ``1e-3`` costs a
        relative distance of about ``1e-3`` times the decades moved; 0 leaves the
        distances alone.
    starts : int
        Starting points: the given weights, then ``starts - 1`` more drawn
        log-uniformly within two decades of them by ``numpy.random.default_rng(seed)``;
        the nearest fit is kept.
    seed : int
        Seed of those draws.
    max_evaluations : int
        Pole evaluations allowed per start (the least-squares budget), >= 1.

    Returns
    -------
    InverseLQR

    Raises
    ------
    ValueError
        Before any work, for target poles that are not finite, not in the open left
        half-plane, not in conjugate pairs or more than ``n``, for bad starting weights
        or counts, and for an ``(A, B)`` that is not stabilizable (PBH test,
        :func:`r50lib.model.uncontrollable_modes`); after the fit, when the weights
        found have no stabilizing ARE solution (:func:`r50lib.riccati.care`'s
        message).

    Examples
    --------
    The double integrator with ``R = 1`` has the closed loop
    ``s^2 + sqrt(q2 + 2 sqrt(q1)) s + sqrt(q1)``: the poles -1 and -2
    (``s^2 + 3 s + 2``) need ``Q = diag(4, 5)``.

    >>> fit = inverse_lqr([[0, 1], [0, 0]], [[0], [1]], [-1, -2], regularization=0)
    >>> np.round(np.diag(fit.Q), 6).tolist(), fit.max_distance < 1e-9, fit.converged
    ([4.0, 5.0], True, True)
    """
    A, B = as_system(A, B)
    n, m = B.shape
    targets = check_poles(poles, n)
    q0 = _start_weights(Q, n, "Q")
    r0 = _start_weights(R, m, "R")
    as_instance(free_R, "free_R", bool, "True or False")
    for value, label in ((starts, "starts"), (max_evaluations, "max_evaluations")):
        as_instance(value, label, int, "an integer")
        if value < 1:
            raise ValueError(f"{label} must be >= 1, got {value}")
    as_instance(seed, "seed", int, "an integer")
    regularization = as_finite_float(regularization, "regularization", nonnegative=True)
    prior = np.log10(np.concatenate([q0, r0[1:] if free_R else []]))
    bad = uncontrollable_modes(A, B)
    if bad.size:
        raise ValueError(f"(A, B) is not stabilizable: the eigenvalue(s) "
                         f"{[_text(v) for v in np.round(bad, 6)]} cannot be moved by B, whatever "
                         f"the weights")
    rng = np.random.default_rng(seed)
    best, evaluations = None, 0
    for start in range(starts):
        if start == 0:
            qs, rs = q0, r0
        else:
            qs = q0 * 10.0 ** rng.uniform(-2.0, 2.0, n)
            rs = r0.copy()
            if free_R:
                rs[1:] = r0[1:] * 10.0 ** rng.uniform(-2.0, 2.0, m - 1)
        q, r, cost, nfev, done = _fit(A, B, targets, qs, rs, free_R, max_evaluations,
                                      regularization, prior)
        evaluations += nfev
        if best is None or cost < best[2]:
            best = (q, r, cost, done)
    q, r, _, converged = best
    Qm, Rm = np.diag(q), np.diag(r)
    P = riccati.care(A, B, Qm, Rm)
    K = np.linalg.solve(Rm, B.T @ P)
    lam = np.linalg.eigvals(A - B @ K)
    lam = lam[np.lexsort((lam.imag, -lam.real))]
    matched, distance = match(lam, targets)
    return InverseLQR(Q=Qm, R=Rm, poles=lam, targets=targets, matched=matched,
                      distance=distance, evaluations=evaluations, starts=starts,
                      converged=converged)


def weights_from_poles(plant, eta, poles, **options) -> tuple[tracking.TrackingDesign, InverseLQR]:
    """The tracking design of eqs. (40)-(44) whose diagonal weights come nearest to ``poles``.

    :func:`inverse_lqr` on the augmented pair of :func:`r50lib.tracking.augment`, then
    :func:`r50lib.tracking.design` with the weights found (checked as every design).

    Parameters
    ----------
    plant : control.StateSpace
        The 14-state R-50 model.
    eta : float
        Tracking weight of eq. (37).
    poles : array_like
        At most 17 target poles (:func:`check_poles`).
    **options
        Of :func:`inverse_lqr` (``Q``, ``R``, ``free_R``, ``starts``, ``seed``,
        ``max_evaluations``).

    Returns
    -------
    design : r50lib.tracking.TrackingDesign
    fit : InverseLQR
        Its ``poles``, ``matched`` and ``distance`` are those of ``design``.
    """
    A, B = tracking.augment(plant, eta)
    check_poles(poles, A.shape[0])
    fit = inverse_lqr(A, B, poles, **options)
    d = tracking.design(plant, eta, fit.Q, fit.R)
    matched, distance = match(d.closed_loop_poles, fit.targets)
    fit = InverseLQR(Q=fit.Q, R=fit.R, poles=d.closed_loop_poles, targets=fit.targets,
                     matched=matched, distance=distance, evaluations=fit.evaluations,
                     starts=fit.starts, converged=fit.converged)
    return d, fit


@dataclass(frozen=True)
class PlacedDesign(tracking.TrackingDesign):
    """A pole-placement gain on the augmented system, as a tracking design (:func:`placed`).

    The fields are those of :class:`r50lib.tracking.TrackingDesign`, with three read
    differently: ``K`` is the gain of ``control.place``, not of eq. (33); ``Q`` and
    ``R`` are the weights it is judged by (not designed with); ``P`` solves the Lyapunov
    equation ``(A - B K)' P + P (A - B K) = -(Q + K' R K)``, so that ``x0' P x0 / 2`` is
    its cost (eq. 44) from ``x0``, and ``riccati_residual`` is the relative residual of
    eq. (32) at that ``P``: 0 only for the optimal gain.

    Attributes
    ----------
    targets : (17,) numpy.ndarray
        The poles asked for (``closed_loop_poles`` are those obtained).
    """

    targets: np.ndarray = None

    def __repr__(self) -> str:
        """One line: the plant, eta and the slowest pole placed.

        Examples
        --------
        >>> from r50lib.model import r50
        >>> from r50lib.tracking import design
        >>> poles = project(design(r50("hover"), 5, 1, 1).closed_loop_poles, min_frequency=1)
        >>> placed(r50("hover"), 5, poles)
        PlacedDesign(R-50 hover, eta=5, 17 poles placed, judged by Q=I, R=I; max Re(pole) = -1)
        """
        return (f"PlacedDesign({self.plant.name}, eta={self.eta:g}, {self.targets.size} poles "
                f"placed, judged by Q={tracking._weight_text(self.Q)}, "
                f"R={tracking._weight_text(self.R)}; max Re(pole) = "
                f"{number(self.closed_loop_poles.real.max())})")


def placed(plant, eta, poles, Q=1.0, R=1.0) -> PlacedDesign:
    """The gain that places all 17 poles of the augmented system, by ``control.place``.

    Parameters
    ----------
    plant : control.StateSpace
        The 14-state R-50 model.
    eta : float
        Tracking weight of eq. (37).
    poles : array_like
        Exactly 17 target poles (:func:`check_poles`), none repeated more often than
        the 4 inputs allow (the rank of ``B``).
    Q, R : optional
        The weights of eq. (44) the gain is judged by (:class:`PlacedDesign`), as
        :func:`r50lib.tracking.check_weights` accepts them; default the paper's Case 3
        ``Q = I``, ``R = I``.

    Returns
    -------
    PlacedDesign

    Raises
    ------
    ValueError
        Before any work, for poles that :func:`check_poles` refuses (``exactly``) or a
        pole repeated more than 4 times; after, when the placed gain misses a target by
        more than :data:`PLACE_TOLERANCE` (relative).

    Notes
    -----
    ``control.place`` (scipy's ``place_poles``, method ``"YT"``) also chooses the
    closed-loop eigenvectors to make the placement robust, iterating towards a
    tolerance; when it stops short it warns, but the poles are placed all the same
    (checked here), so the warning is not passed on.
    """
    import control  # at first use: python-control takes seconds to import
    tracking._plant_matrices(plant)
    eta, Qm, Rm = tracking.check_weights(eta, Q, R)
    A, B = tracking.augment(plant, eta)
    targets = check_poles(poles, A.shape[0], exactly=True)
    rank = np.linalg.matrix_rank(B)
    _, counts = np.unique(np.round(targets, 12), return_counts=True)
    if counts.max() > rank:
        raise ValueError(f"poles: a pole is repeated {counts.max()} times; a placement with "
                         f"{rank} independent inputs allows at most {rank}")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Convergence was not reached",
                                category=UserWarning)
        K = np.asarray(control.place(A, B, targets), dtype=float)
    Acl = A - B @ K
    lam = np.linalg.eigvals(Acl)
    lam = lam[np.lexsort((lam.imag, -lam.real))]
    _, distance = match(lam, targets)
    if distance.max() > PLACE_TOLERANCE:
        raise ValueError(f"poles: control.place misses a target by a relative "
                         f"{distance.max():.2g} > {PLACE_TOLERANCE:g}")
    P = sla.solve_continuous_lyapunov(Acl.T, -(Qm + K.T @ Rm @ K))
    P = 0.5 * (P + P.T)
    res = riccati.residual(A, B, Qm, Rm, P)
    return PlacedDesign(plant=plant, eta=eta, Q=Qm, R=Rm, A=A, B=B, K=K, P=P,
                        closed_loop_poles=lam, riccati_residual=res, targets=targets)


def compare(designs: Mapping[str, tracking.TrackingDesign], reference: Reference, *,
            heli: R50 | None = None, dt: float = 0.01) -> pd.DataFrame:
    """Designs side by side: poles, input peaks and tracking error, linear and truth model.

    Each design's sampled loop is measured by :func:`r50lib.margins.at_input` (gain,
    phase and disk margins at the plant input, the smallest over the inputs), and it is
    flown along ``reference`` twice: on its own linear design model by
    :func:`r50lib.simulation.simulate` (unbounded: the inputs the gain asks for) and on
    the quasi-nonlinear truth model by :func:`r50lib.controller.paper_law` (saturated by
    eq. 56, as the paper flies Case 3) and :func:`r50lib.flight.fly`, from hover at the
    start. Errors are against the reference's position, inertial frame.

    Parameters
    ----------
    designs : mapping of str to r50lib.tracking.TrackingDesign
        E.g. the paper's Case 3, a design of :func:`weights_from_poles` and one of
        :func:`placed`, keyed by the row label.
    reference : r50lib.trajectories.Reference
        A feasible reference (:func:`r50lib.trajectories.feasible_trajectory`), flown by
        both models.
    heli : r50lib.nonlinear.R50, optional
        The truth model; default ``R50()``.
    dt : float
        Sample period in s.

    Returns
    -------
    pandas.DataFrame
        One row per design, columns :data:`COMPARE_COLUMNS`; a truth flight that parts
        from its reference by more than :data:`LOST_DISTANCE` has the time it did and no
        error measures.
    """
    if not isinstance(designs, Mapping) or not designs:
        raise ValueError("designs must be a non-empty mapping of labels to TrackingDesign")
    for label, d in designs.items():
        as_instance(d, f"designs[{label!r}]", tracking.TrackingDesign,
                    "a TrackingDesign (r50lib.tracking.design or pole_weights.placed)")
    as_instance(reference, "reference", Reference, "a Reference")
    heli = R50() if heli is None else as_instance(heli, "heli", R50, "an R50")
    rows = {}
    for label, d in designs.items():
        sim = simulate(d, reference, dt)
        lin = metrics.tracking_mse(sim, frame="inertial")
        peak = metrics.peak_input_deg(sim)
        law = paper_law(d, reference, dt, bounds="saturate", label=label)
        flown = fly(heli, law, reference, dt)
        truth = metrics.tracking_mse(flown, frame="inertial")
        row = {"slowest_pole": float(d.closed_loop_poles.real.max()),
               "fastest_pole": float(np.abs(d.closed_loop_poles).max()),
               "max_gain": float(np.abs(d.K).max())}
        row.update({f"linear_peak_{name.removeprefix('delta_')}_deg": float(peak[name])
                    for name in INPUT_NAMES})
        row["linear_rms_error_ft"] = float(np.sqrt(lin[["N", "E", "A"]].sum()))
        row["linear_max_heading_deg"] = float(np.rad2deg(np.abs(wrap_angle(
            sim.x[:, STATE_NAMES.index("psi")])).max()))
        row["sampled_radius"] = spectral_radius(d, dt)
        row.update(margins.at_input(d, dt).min().to_dict())
        distance = np.linalg.norm(flown.inertial_error, axis=1)
        lost = distance > LOST_DISTANCE
        measures = {"truth_rms_error_ft": float(np.sqrt(truth[["N", "E", "A"]].sum())),
                    "truth_max_error_ft": float(np.max(distance)),
                    "truth_max_heading_deg": float(np.rad2deg(np.abs(flown.heading_error).max())),
                    "truth_saturated_fraction": metrics.saturated_fraction(flown)}
        row.update({k: np.nan if lost.any() else v for k, v in measures.items()})
        row["truth_stable"] = flown.stable
        row["truth_lost_at_s"] = float(flown.t[np.argmax(lost)] - flown.t[0]) if lost.any() \
            else np.nan
        rows[label] = row
    return pd.DataFrame.from_dict(rows, orient="index", columns=list(COMPARE_COLUMNS))
