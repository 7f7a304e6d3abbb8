"""Bounded control, paper Section 3.3, eqs. (45)-(56): saturated LQR, the bounded optimum, MPC.

The module holds one concept: bounded control, eqs. 45-56.

The paper derives the bounded control from Pontryagin's minimum principle: with the
Hamiltonian of eq. (49) and a diagonal R, the minimizer over the box of eqs. (45)-(48)
is the unbounded control ``u~ = -R^-1 B' p`` (eqs. 51, 55) clipped to the limits
(eq. 56). It then warns that clipping the *unbounded solution* is not the bounded
optimum. Both statements hold (NOTES erratum 10): eq. (56) is exact when ``p`` is the
costate of the **bounded** two-point boundary-value problem, not ``p = P x``. This
module computes three things so the difference can be measured:

* :func:`saturated` -- eq. (56) with ``p = P x_aug``: the LQR law clipped, in closed loop
  (:func:`r50lib.simulation.simulate` with ``bounds="saturate"``);
* :func:`optimal` -- the true finite-horizon bounded optimum on the zero-order-hold
  grid, with its discrete costate, for which eq. (56) holds to the solver tolerance;
* :func:`mpc` -- receding horizon: the bounded optimum over a sliding preview window,
  re-solved at every sample from the current state, first input applied.

Beyond them, the first design criterion of the paper's concluding remarks under the same
limits: :func:`minimum_time`, the least horizon in which the bounded problem meets a
terminal condition (its building blocks and the other two criteria are in
:mod:`r50lib.waypoint`), and :func:`to_waypoint`, a tracking design's bounded optimum to
a fixed waypoint, to set beside it.

The discrete problem (eq. 44 sampled, under eqs. 45-48)
--------------------------------------------------------------------
With ``z = [position; x]`` (:func:`r50lib.tracking.position_augmented`), ZOH matrices
``Phi, Gamma`` (:func:`r50lib.discretize.zoh`) and ``x_aug = M z + c_k``,
``M = blockdiag(-eta I_3, I_14)``, ``c_k = [eta r_k; 0]`` (so the error is
``e = eta (r - position)``):

.. math::

    J = \\sum_{k=0}^{N-1} dt \\left(e_{k+1}^T Q_e e_{k+1} + x_{k+1}^T Q_x x_{k+1}
        + u_k^T R u_k\\right) = \\sum_{k=0}^{N-1} dt \\left(x_{aug,k+1}^T Q\\, x_{aug,k+1}
        + u_k^T R u_k\\right),

    z_{k+1} = \\Phi z_k + \\Gamma u_k, \\quad z_0 = 0, \\qquad
    -M_i^- \\le u_{i,k} \\le M_i^+ .

``Q = blockdiag(Q_e, Q_x)`` is the design's 17x17 weight (any cross terms included).
Note ``J`` has no factor 1/2 and weights the state *after* each input (right end of
each hold interval); :func:`r50lib.metrics.cost` evaluates this same ``J`` for any run.

Costate convention
------------------
``costate[k]`` (k = 0..N) is the discrete costate in the paper's augmented coordinates,
scaled to the paper's eq. (49): ``p_k = 1/2 M^-T dJ*/dz_k``, where ``dJ*/dz_k`` is the
multiplier of the dynamics ``z_{k+1} = Phi z_k + Gamma u_k`` (the gradient of the
optimal cost-to-go). The factor 1/2 undoes ``J``'s missing 1/2, so ``p_k`` tends to the
continuous costate ``p(t_k)`` of eqs. (49)-(51) as ``dt -> 0``. With it, eq. (56) reads

.. math::

    u_k = \\mathrm{clip}\\left(-R^{-1} (\\Gamma_{aug} / dt)^T p_{k+1}\\right), \\qquad
    \\Gamma_{aug} = M \\Gamma = [0; \\Gamma_x],

(``Gamma_aug / dt -> B_aug`` of eq. 43), and ``pmp_residual`` is the largest violation
of it over the run. For a non-diagonal R the projected form
``u - clip(u - D^-1 (R u + (Gamma_aug / dt)' p))``, ``D = diag(R)``, is used; it equals
the above for a diagonal R (eq. 53) and is zero exactly at the optimum in both cases.

Method
------
A primal-dual interior point method (Mehrotra predictor-corrector) on the box, whose
Newton steps are time-varying LQ problems solved by a backward Riccati recursion over
partially condensed blocks of stages (:mod:`r50lib.qp`), finished by active-set
steps: O(N) per iteration, about 20 iterations, and numerically stable although the
plant is open-loop unstable over the whole flight. The same problem as one generic
sparse QP (OSQP, Clarabel; ``tests/qp_reference.py``) is the reference in the tests and
benchmarks. A solve that does not reach ``tol`` is reported (``converged``, with the
residuals) and warned about (:class:`r50lib.qp.ConvergenceWarning`), never returned as
the optimum silently. The solves and their setup run with a single BLAS thread
(``threadpoolctl``): their thousands of small products gain nothing from threads and
lose a lot to contention on a busy machine.
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass, fields

import numpy as np
import pandas as pd
from threadpoolctl import ThreadpoolController

from . import metrics, qp, riccati
from ._validation import as_choice, as_finite_array, as_finite_float, as_instance, as_progress
from .digits import number
from .limits import to_bounds
from .simulation import Simulation, loop_matrices, simulate
from .tracking import AUG_STATE_NAMES, TrackingDesign
from .trajectories import Reference
from .waypoint import (
    MAX_STEPS,
    POSITION_STATE_NAMES,
    TERMINAL_TOLERANCE,
    TerminalProblem,
    reach,
    terminal_problem,
)

__all__ = ["COMPARE_HORIZON", "TERMINAL_COSTS", "BoundedSolution", "saturated", "optimal", "mpc",
           "compare", "checked_box"]

#: Receding-horizon preview (s) of :func:`compare` and of ``reproduce``: a 2 s window
#: loses Cases 3-4, 5 s comes within 0.1 % of the bounded optimum's cost.
COMPARE_HORIZON = 5.0
#: Accepted ``terminal`` values of :func:`mpc`.
TERMINAL_COSTS = ("lqr", None)

#: Smallest and largest accepted solver tolerance.
_TOL_RANGE = (1e-12, 1e-2)


@dataclass(frozen=True, kw_only=True, repr=False)
class BoundedSolution(Simulation):
    """A bounded run (:func:`optimal` or :func:`mpc`) with its optimality certificate.

    It is a :class:`r50lib.simulation.Simulation`, hence a :class:`r50lib.metrics.Run`
    (same attributes: ``t``, ``x``, ``u``, ``position``, ``error``, ``local_position``,
    ``local_velocity``, ``reference``, ``design``, ``bounds`` = the method name,
    ``lower``, ``upper``), so every function of :mod:`r50lib.metrics` and
    :mod:`r50lib.plots` accepts it. ``spectral_radius`` is NaN (no fixed linear
    feedback): ``stable`` means the run did not diverge.

    Attributes
    ----------
    costate : (N + 1, 17) numpy.ndarray
        Discrete costate ``p_k`` in the augmented coordinates of eq. (41), scaled to
        eq. (49) (see the module docstring). For :func:`mpc`, ``p_{k+1}`` is the costate
        of the window solved at step k (the one whose first input was applied).
    cost : float
        The discrete cost ``J`` (module docstring) of the run.
    pmp_residual : float
        ``max_k |u_k - clip(-R^-1 (Gamma_aug/dt)' p_{k+1})|`` in rad: eq. (56) with the
        bounded problem's costate (projected form with ``diag(R)`` for a non-diagonal R).
    iterations : int
        Interior-point iterations (summed over the windows for :func:`mpc`).
    solve_time : float
        Wall time of the solver(s) in s.
    solve_times : numpy.ndarray
        Per-solve wall times in s: one entry for :func:`optimal`, N for :func:`mpc`.
    converged : bool
        Every solve reached ``tol`` (otherwise a :class:`r50lib.qp.ConvergenceWarning`
        was issued).
    """

    costate: np.ndarray
    cost: float
    pmp_residual: float
    iterations: int
    solve_time: float
    solve_times: np.ndarray
    converged: bool

    def _verdicts(self) -> list[str]:
        """The run's verdicts, then the cost and how the solver ended."""
        solver = "converged" if self.converged else "not converged"
        return [*super()._verdicts(), f"cost {number(self.cost)}",
                f"{solver} in {self.iterations} iterations"]

    def _signals(self) -> list[tuple[tuple[str, ...], np.ndarray]]:
        """The columns of :meth:`Simulation.to_frame` plus the costate ``p_<state>``."""
        return [*super()._signals(), (tuple(f"p_{s}" for s in AUG_STATE_NAMES), self.costate)]


def saturated(design: TrackingDesign, reference: Reference, dt=0.01, limits=None) -> Simulation:
    """Eq. (56) with ``p = P x_aug``: the LQR law of eq. (33), clipped, in closed loop.

    This is what the paper warns is *not* the bounded optimum. Each input is clipped to
    eqs. (45)-(48) at every sample; saturation opens the loop, so an aggressive design
    can diverge although its linear loop is stable: check ``.stable`` / ``.diverged``.

    Parameters
    ----------
    design : TrackingDesign
    reference : Reference
        Resampled onto ``t_0 + k dt`` (linear interpolation).
    dt : float, optional
        Sample period in s, ``0 < dt <= reference.duration``.
    limits : optional
        Limits in degrees for :func:`r50lib.limits.to_bounds`; default eqs. (45)-(48).

    Returns
    -------
    Simulation
        ``bounds == "saturate"``.
    """
    return simulate(design, reference, dt=dt, bounds="saturate", limits=limits)


def checked_box(limits, tol) -> tuple[np.ndarray, np.ndarray, float]:
    """The box of eqs. (45)-(48) and the solver tolerance of a bounded problem, checked.

    Parameters
    ----------
    limits : optional
        Degrees, :func:`r50lib.limits.to_bounds`; the box must contain zero input
        (``lower <= 0 <= upper`` for every input).
    tol : float
        In ``[1e-12, 1e-2]``.

    Returns
    -------
    lower, upper : (4,) numpy.ndarray
        rad.
    tol : float

    Raises
    ------
    ValueError
        Naming ``limits`` or ``tol``.
    """
    lower, upper = to_bounds(limits)
    if np.any(lower > 0) or np.any(upper < 0):
        raise ValueError(f"limits must contain zero input (lower <= 0 <= upper for every input), "
                         f"got lower={np.rad2deg(lower).tolist()}, upper={np.rad2deg(upper).tolist()} "
                         f"degrees")
    tol = as_finite_float(tol, "tol", positive=True)
    if not _TOL_RANGE[0] <= tol <= _TOL_RANGE[1]:
        raise ValueError(f"tol must be in [{_TOL_RANGE[0]:g}, {_TOL_RANGE[1]:g}], got {tol:g}")
    return lower, upper, tol


def _check(design, reference, dt, limits, tol, initial):
    """Validate the common arguments before any work: ``(dt, lower, upper, tol, z0)``."""
    as_instance(design, "design", TrackingDesign, "a TrackingDesign (r50lib.tracking.design)")
    as_instance(reference, "reference", Reference, "a Reference (r50lib.trajectories)")
    dt = as_finite_float(dt, "dt", positive=True)
    if dt > reference.duration:
        raise ValueError(f"dt must be in (0, {reference.duration:g}] s (the reference "
                         f"duration), got {dt:g}")
    lower, upper, tol = checked_box(limits, tol)
    n = len(AUG_STATE_NAMES)
    z0 = np.zeros(n) if initial is None else as_finite_array(initial, "initial", shape=(n,))
    return dt, lower, upper, tol, z0


def _window(horizon, dt: float) -> int:
    """The MPC window in steps, ``round(horizon / dt) >= 2``, or ValueError."""
    horizon = as_finite_float(horizon, "horizon", positive=True)
    window = int(round(horizon / dt))
    if window < 2:
        raise ValueError(f"horizon must be at least two steps (>= {2 * dt:g} s at dt = {dt:g}), "
                         f"got {horizon:g} s")
    return window


@functools.cache
def _blas() -> ThreadpoolController:
    """The BLAS libraries, found once: ``threadpool_limits`` looks them up again at every
    call (milliseconds, once scipy and numba are loaded)."""
    return ThreadpoolController()


class _Setup:
    """The discrete problem data of the module docstring for one design, grid and bounds."""

    def __init__(self, design: TrackingDesign, ref: Reference, dt: float, lower, upper):
        self.design, self.ref, self.dt = design, ref, dt
        self.Phi, self.Gamma, self.M = loop_matrices(design, dt)
        Q, R = design.Q, design.R
        self.Hz = 2.0 * dt * self.M.T @ Q @ self.M
        self.Hu = 2.0 * dt * R
        n = self.M.shape[0]
        offsets = np.zeros((ref.t.size, n))
        offsets[:, :3] = design.eta * ref.xyz
        self.offsets = offsets                               # c_k, k = 0..N
        self.hz_all = 2.0 * dt * (offsets @ Q) @ self.M       # linear cost of z_k
        self.lower, self.upper = lower, upper
        self.condenser = qp.Condenser(self.Phi, self.Gamma, self.Hz, self.Hu, qp.BLOCK_INVARIANT)
        self.full = qp.BoxLQ(Phi=self.Phi, Gamma=self.Gamma, z0=np.zeros(n), Hz=self.Hz,
                              hz=self.hz_all[1:], Hu=self.Hu, lower=lower, upper=upper)

    def problem(self, z0, first: int, last: int, terminal: np.ndarray | None = None) -> qp.BoxLQ:
        """The window of inputs ``u_first..u_{last-1}`` starting from ``z_first = z0``.

        ``terminal`` (17x17, augmented coordinates) adds ``x_aug,last' V x_aug,last``
        with the reference frozen at its value at ``last``.
        """
        extra = None
        if terminal is not None:
            VM = terminal @ self.M
            extra = (2.0 * self.M.T @ VM, 2.0 * VM.T @ self.offsets[last])
        return self.full.window(first, last, z0, extra)

    def lqr_cost_to_go(self) -> np.ndarray:
        """``V`` with ``x' V x`` the unbounded infinite-horizon optimum of ``J`` from x.

        Discrete ARE in augmented coordinates (``A_d = M Phi M^-1``, ``B_d = M Gamma``;
        a fixed reference leaves them unchanged because position is a pure integrator),
        stage weights ``dt Q`` and ``dt R``; ``J`` weights the state after each input,
        so ``V = P - dt Q``.
        """
        A_d = self.M @ self.Phi @ np.linalg.inv(self.M)
        B_d = self.M @ self.Gamma
        P = riccati.dare(A_d, B_d, self.dt * self.design.Q, self.dt * self.design.R)
        V = P - self.dt * self.design.Q
        return 0.5 * (V + V.T)

    def costate(self, lam: np.ndarray) -> np.ndarray:
        """Solver multipliers (d J / d z) to the paper-scaled augmented costate."""
        return 0.5 * np.linalg.solve(self.M.T, lam.T).T

    def pmp_residual(self, u: np.ndarray, costate_next: np.ndarray) -> float:
        """Eq. (56) violation for inputs ``u_k`` and costates ``p_{k+1}`` (projected form)."""
        R = self.design.R
        B = self.M @ self.Gamma / self.dt                     # Gamma_aug / dt
        grad = u @ R + costate_next @ B
        return qp.box_residual(u, grad, np.diag(R), self.lower, self.upper)

    def result(self, method, z, u, costate, iterations, times, converged, limits):
        sim = Simulation.from_states(self.design, self.ref, z, u, bounds=method, limits=limits)
        base = {f.name: getattr(sim, f.name) for f in fields(Simulation)}
        return BoundedSolution(**base, costate=costate, cost=metrics.cost(sim),
                               pmp_residual=self.pmp_residual(u, costate[1:]),
                               iterations=int(iterations), solve_time=float(np.sum(times)),
                               solve_times=np.asarray(times, dtype=float),
                               converged=bool(converged))


def optimal(design: TrackingDesign, reference: Reference, dt=0.05, limits=None, tol=1e-6,
            *, initial=None) -> BoundedSolution:
    """The finite-horizon bounded optimum of eq. (44) under eqs. (45)-(48), on the ZOH grid.

    Minimizes the discrete cost ``J`` of the module docstring over the whole reference
    (N = floor(duration / dt) held inputs), subject to the dynamics and the box. At the
    solution eq. (56) holds with the bounded problem's own costate
    (``pmp_residual`` <= ``tol``, up to the rounding of the gradient ``u R + p' B`` it
    is evaluated from: about ``eps max|p' B| / r`` when the costates are large, as from
    a far-off ``initial`` state), which is what distinguishes it from :func:`saturated`.

    Parameters
    ----------
    design : TrackingDesign
        Supplies the plant, eta, Q and R (the LQR gain is not used).
    reference : Reference
        Resampled onto ``t_0 + k dt`` by linear interpolation (``Reference.resample``).
    dt : float, optional
        Hold period in s, ``0 < dt <= reference.duration``. Default 0.05 (20 Hz).
    limits : optional
        Limits in degrees for :func:`r50lib.limits.to_bounds` (symmetric half-widths or
        a ``(lower, upper)`` pair); default the paper's eqs. (45)-(48).
    tol : float, optional
        In ``[1e-12, 1e-2]``: the largest allowed ``pmp_residual`` (rad) and scaled
        residual of the dynamics and of the costate equation.
    initial : (17,) array_like, optional
        ``z_0 = [position (ft, z down); x]``; zero (hover at the origin) by default.

    Returns
    -------
    BoundedSolution
        ``bounds == "optimal"``.

    Raises
    ------
    ValueError
        For an argument of the wrong type or out of range, or limits that exclude zero
        input (before any work).

    Warns
    -----
    r50lib.qp.ConvergenceWarning
        When the solve stops before ``tol`` (``converged`` is then False).

    Examples
    --------
    >>> from r50lib.model import r50
    >>> from r50lib.tracking import design
    >>> from r50lib.trajectories import from_waypoints
    >>> ref = from_waypoints([(40, 0, 5)], speed=10, dt=0.05, hold=1)
    >>> sol = optimal(design(r50("cruise"), eta=5, Q=1, R=1), ref)
    >>> bool(sol.pmp_residual <= 1e-6 and sol.converged)
    True
    """
    dt, lower, upper, tol, z0 = _check(design, reference, dt, limits, tol, initial)
    ref = reference.resample(dt)
    steps = ref.t.size - 1
    with _blas().limit(limits=1, user_api="blas"):
        setup = _Setup(design, ref, dt, lower, upper)
        sol = qp.solve(setup.problem(z0, 0, steps), tol=tol, condenser=setup.condenser,
                        warn=False)
        result = setup.result("optimal", sol.z, sol.u, setup.costate(sol.lam), sol.iterations,
                              [sol.solve_time], sol.converged, limits)
    if not result.converged:
        warnings.warn(f"bounded.optimal did not converge: {sol.iterations} iterations, KKT "
                      f"residual {sol.residual:.2e}, pmp_residual {result.pmp_residual:.2e} rad "
                      f"(tol = {tol:.1e}); the result is not the bounded optimum",
                      qp.ConvergenceWarning, stacklevel=2)
    return result


def mpc(design: TrackingDesign, reference: Reference, dt=0.05, horizon=2.0, limits=None,
        tol=1e-6, *, terminal="lqr", initial=None, progress=None) -> BoundedSolution:
    """Receding-horizon bounded control: eq. (56) re-solved from every sampled state.

    At each sample k the bounded problem of :func:`optimal` is solved over the window
    of the next ``H = round(horizon / dt)`` inputs (fewer near the end of the
    reference: the window never runs past it), starting from the current state and
    with the reference previewed over the window; its first input is applied for one
    hold period and the plant advances exactly (ZOH). Each solve is warm-started from
    the previous window's solution shifted by one step (:func:`r50lib.qp.shift`; and
    re-solved from a cold start if that fails to converge).

    A window that ends before the reference does is closed by a terminal cost
    approximating the cost-to-go beyond it: by default the unbounded discrete LQR
    value ``x_aug' V x_aug`` of the same weights (discrete ARE), with the reference
    held at its value at the window's end. Without it a short window on this open-loop
    unstable plant can lose the loop. A window that reaches the end of the reference
    has no terminal cost, like :func:`optimal`: with a horizon covering the whole
    reference every window is the tail of the first, so by the principle of optimality
    the run equals :func:`optimal` (to the tolerance).

    Parameters
    ----------
    design, reference, dt, limits, tol, initial
        As in :func:`optimal`.
    horizon : float, optional
        Preview window in s, at least two steps (``horizon >= 2 dt``). Default 2 s.
    terminal : {"lqr", None}, optional
        Terminal cost of windows that end before the reference: ``"lqr"`` (default,
        see above) or ``None`` (plain truncated horizon).
    progress : callable, optional
        Called as ``progress(done, total)`` after each window (``total`` windows, one
        per sample), e.g. to drive a progress bar; its return value is ignored.

    Returns
    -------
    BoundedSolution
        ``bounds == "mpc"``; ``solve_times`` has one entry per sample,
        ``costate[k + 1]`` is the costate of the window solved at step k.

    Raises
    ------
    ValueError
        For an argument of the wrong type or out of range, or limits that exclude zero
        input (before any work).

    Warns
    -----
    r50lib.qp.ConvergenceWarning
        Once, with their count, when windows stop before ``tol`` (even from a cold
        start); ``converged`` is then False.

    Notes
    -----
    The window must see far enough ahead for the plant's slow unstable oscillation
    under the tight cyclic limits: with the paper's Case 3-4 weights on our rebuilt
    trajectories a 2 s window (the default) loses the loop, even with the terminal
    cost, while 5 s tracks as well as :func:`optimal` (``benchmarks/bench_bounded.py``
    measures both).
    """
    dt, lower, upper, tol, z0 = _check(design, reference, dt, limits, tol, initial)
    window = _window(horizon, dt)
    as_choice(terminal, "terminal", TERMINAL_COSTS)
    as_progress(progress)
    ref = reference.resample(dt)
    setup = _Setup(design, ref, dt, lower, upper)
    V = setup.lqr_cost_to_go() if terminal == "lqr" else None
    steps = ref.t.size - 1
    n, m = setup.Gamma.shape
    z = np.empty((steps + 1, n))
    u = np.empty((steps, m))
    costate = np.empty((steps + 1, n))
    times = np.empty(steps)
    z[0] = z0
    sol, iterations, failed = None, 0, 0
    with _blas().limit(limits=1, user_api="blas"):
        for k in range(steps):
            last = min(k + window, steps)
            start = time.perf_counter()
            closing = V if last < steps else None
            problem = setup.problem(z[k], k, last, closing)
            warm = None if sol is None else qp.shift(sol, problem)
            sol = qp.solve(problem, tol=tol, warm=warm, condenser=setup.condenser, warn=False)
            if not sol.converged and warm is not None:
                # A warm start can be a poor interior point; the cold start is robust.
                sol = qp.solve(problem, tol=tol, condenser=setup.condenser, warn=False)
            times[k] = time.perf_counter() - start
            iterations += sol.iterations
            failed += not sol.converged
            u[k] = sol.u[0]
            z[k + 1] = setup.Phi @ z[k] + setup.Gamma @ u[k]
            lam = setup.costate(sol.lam[:2])
            if k == 0:
                costate[0] = lam[0]
            costate[k + 1] = lam[1]
            if progress is not None:
                progress(k + 1, steps)
    if failed:
        warnings.warn(f"bounded.mpc: {failed} of {steps} windows did not converge (tol = {tol:.1e}); "
                      f"their inputs are not the window optima", qp.ConvergenceWarning, stacklevel=2)
    return setup.result("mpc", z, u, costate, iterations, times, failed == 0, limits)


def compare(design: TrackingDesign, reference: Reference, dt=0.05, limits=None,
            horizon=COMPARE_HORIZON, tol=1e-6) -> pd.DataFrame:
    """The three bounded methods side by side on one reference (Cases 3-4).

    Runs :func:`saturated`, :func:`optimal` and :func:`mpc` on the same ZOH grid and
    limits and tabulates :func:`r50lib.metrics.summary` (Table 2 MSE per axis in the
    local frame of eq. 58, peak ``|u|`` per channel in degrees, fraction of steps with
    an input on a bound, the discrete cost ``J`` of eq. 44 that :func:`optimal`
    minimizes, stable), the same MSE in the body-integrated frame the controller tracks
    (``mse_<axis>_body``; the local-frame position of eq. 58 rotates the integrated
    position by the current attitude, so it differs once the heading wanders) and the
    solve time.

    Parameters
    ----------
    design, reference, dt, limits, tol
        As in :func:`optimal` (``tol`` is not used by :func:`saturated`).
    horizon : float, optional
        MPC preview window in s (see :func:`mpc`); default :data:`COMPARE_HORIZON`,
        long enough for Cases 3-4 (the 2 s default of :func:`mpc` loses them).

    Returns
    -------
    pandas.DataFrame
        Indexed by method: ``saturated``, ``optimal``, ``mpc``.
    """
    dt = _check(design, reference, dt, limits, tol, None)[0]
    _window(horizon, dt)
    runs = {
        "saturated": saturated(design, reference, dt=dt, limits=limits),
        "optimal": optimal(design, reference, dt=dt, limits=limits, tol=tol),
        "mpc": mpc(design, reference, dt=dt, horizon=horizon, limits=limits, tol=tol),
    }
    rows = {}
    for name, run in runs.items():
        row = metrics.summary(run)
        body = metrics.tracking_mse(run, frame="body")
        row.update({f"mse_{axis.lower()}_body": float(body[axis]) for axis in body.index})
        row["solve_time"] = getattr(run, "solve_time", float("nan"))
        rows[name] = row
    return pd.DataFrame.from_dict(rows, orient="index").rename_axis("method")


# ---------------------------------------------------------------------------------
# The concluding remarks' first criterion: minimum time to a waypoint (eqs. 45-48).
# ---------------------------------------------------------------------------------

__all__ += ["MinimumTime", "minimum_time", "to_waypoint"]


@dataclass(frozen=True, repr=False)
class MinimumTime:
    """The minimum-time flight to a terminal state (:func:`minimum_time`).

    Attributes
    ----------
    feasible : bool
        A horizon within ``max_time`` meets the terminal condition; otherwise the search
        says so here and ``t``, ``x``, ``u`` are None and ``t_min`` is NaN.
    t_min : float
        s, ``N_min dt``: the smallest horizon found feasible.
    t : (N + 1,) numpy.ndarray or None
        Sample times ``k dt``, s.
    x : (N + 1, n) numpy.ndarray or None
        States (``x[0] = x0``), propagated exactly under the held inputs.
    u : (N, m) numpy.ndarray or None
        Held inputs, in the plant's units (rad for the R-50), inside the box.
    miss : float
        Scaled terminal miss ``|(x_N - target) / tolerance|_2`` (<= 1), NaN if infeasible.
    problem : TerminalProblem
        The plant, box, target and tolerance searched.
    searched : dict
        Every horizon solved (samples) and its scaled miss, in the order solved.
    converged : bool
        Every feasibility solve reached its tolerance.
    solve_time : float
        Wall time of the search, s.
    """

    feasible: bool
    t_min: float
    t: np.ndarray | None
    x: np.ndarray | None
    u: np.ndarray | None
    miss: float
    problem: TerminalProblem
    searched: dict
    converged: bool
    solve_time: float

    def __repr__(self) -> str:
        """One line: the minimum time (or that there is none within the search) and the miss."""
        if not self.feasible:
            longest = max(self.searched) * self.problem.dt
            return (f"MinimumTime(infeasible: no horizon up to {number(longest)} s meets the "
                    f"terminal condition)")
        return (f"MinimumTime(t_min {number(self.t_min)} s = {self.u.shape[0]} samples, miss "
                f"{number(self.miss, 2)} tolerance, {len(self.searched)} horizons solved)")

    @property
    def steps(self) -> int:
        """``N_min``, samples (0 when infeasible)."""
        return 0 if self.u is None else int(self.u.shape[0])

    def interior(self, margin: float = 1e-3) -> np.ndarray:
        """Samples with an input strictly inside its bounds, per input: the switches.

        An input counts as on a bound within ``margin`` of the box's half-width.

        Returns
        -------
        (m,) numpy.ndarray of int
        """
        if self.u is None:
            return np.zeros(self.problem.Gamma.shape[1], dtype=int)
        tp = self.problem
        gap = margin * 0.5 * (tp.upper - tp.lower)
        inside = (self.u > tp.lower + gap) & (self.u < tp.upper - gap)
        return inside.sum(axis=0)

    def reference(self, hold: float = 0.0) -> Reference:
        """The optimal path as a reference for the truth model's trackers, then ``hold`` s of hover.

        Only for the R-50 plant of :func:`r50lib.waypoint.with_position`: north, east and
        altitude are ``x_pos``, ``y_pos`` and ``-z_pos`` (the linear model's heading stays
        near zero, so its body-integrated position is the local one of eq. 58 to first
        order), the velocities ``u``, ``v``, ``-w`` (their derivatives in this model).

        Parameters
        ----------
        hold : float
            Hover at the waypoint after ``t_min``, s, >= 0.

        Returns
        -------
        Reference
        """
        hold = as_finite_float(hold, "hold", nonnegative=True)
        names = self.problem.state_names
        if names[:3] != POSITION_STATE_NAMES or self.t is None:
            raise ValueError("reference needs a feasible minimum-time flight of an R-50 model "
                             "(r50lib.waypoint.with_position)")
        up = np.array([1.0, 1.0, -1.0])
        position = self.x[:, :3] * up
        velocity = self.x[:, [names.index(s) for s in ("u", "v", "w")]] * up
        t = self.t
        if hold > 0:
            extra = self.problem.dt * np.arange(1, int(np.ceil(hold / self.problem.dt)) + 1)
            t = np.concatenate([t, t[-1] + extra])
            position = np.vstack([position, np.repeat(position[-1:], extra.size, axis=0)])
            velocity = np.vstack([velocity, np.zeros((extra.size, 3))])
        return Reference(t=t, position=position, velocity=velocity)

    def to_frame(self) -> pd.DataFrame:
        """States and inputs against time (the inputs held from each sample; NaN at the end)."""
        if self.t is None:
            raise ValueError("an infeasible search has no trajectory")
        tp = self.problem
        u = np.vstack([self.u, np.full((1, self.u.shape[1]), np.nan)])
        data = np.hstack([self.x, u])
        return pd.DataFrame(data, columns=list(tp.state_names) + list(tp.input_names),
                            index=pd.Index(self.t, name="t"))


def minimum_time(plant, target, x0=None, dt=0.05, limits=None, max_time=60.0, *,
                 tolerance=TERMINAL_TOLERANCE) -> MinimumTime:
    """Criterion 1 of the concluding remarks: fly to a waypoint in minimum time, eqs. (45)-(48).

    The smallest horizon ``N`` (a multiple of ``dt``) for which some admissible held input
    sequence brings ``x0`` to the terminal condition ``|(x_N - target) / tolerance|_2 <= 1``:
    the discrete minimum-time problem. Each horizon's feasibility is decided by the
    structured solver (:func:`reach`); the search doubles ``N`` from 1 until a horizon is
    feasible, then bisects between the last infeasible and the first feasible one, so
    the answer's predecessor ``N_min - 1`` has been solved and found infeasible.

    Bisection needs feasibility to be monotone in N. It is for the exact terminal
    equality when the target is an equilibrium held by an input strictly inside the box
    (:func:`terminal_problem` checks it): reach the target in N steps, then hold that
    input, and N + 1 steps reach it too. Within a tolerance one more held sample moves
    the final state by ``(Phi - I)(x_N - target)``, a fraction ``O(dt)`` of the miss,
    so monotonicity holds up to that margin; the tests check the horizons just below
    ``N_min`` on the examples.

    The answer has Pontryagin's structure: by the minimum principle the inputs of the
    minimum-time problem sit on their bounds (eq. 56 with the costate of the terminal
    condition, ``R -> 0``) except at the switches, or along singular arcs where the
    switching function vanishes (:meth:`MinimumTime.interior` counts the samples off the
    bounds). On a double integrator with ``|u| <= 1`` from rest to rest over ``d`` it is
    ``u = +1`` then ``-1``, ``t_min = 2 sqrt(d)`` in continuous time. In discrete time
    the minimum-time input is unique only when the continuous minimum falls on the grid;
    otherwise ``N_min dt`` exceeds it by a fraction of a sample, many inputs reach the
    target in ``N_min`` samples, and the one returned, the least regularized of
    :func:`r50lib.waypoint.reach`, spends that spare fraction on a few more samples just
    inside the bounds. On the R-50 the cyclics are bang-bang and pedal and collective
    singular (chapter 11).

    Parameters
    ----------
    plant : control.StateSpace
        Continuous time. An R-50 model (:func:`r50lib.model.r50`) gets its position
        states first (:func:`with_position`): 17 states ``x_pos, y_pos, z_pos, u, ...``.
    target : (n,) array_like
        The terminal state as an equality (within ``tolerance``); for the R-50 the
        waypoint's position (ft, z down) and every other state at hover trim (zero).
        An equilibrium held by an input strictly inside the box (see
        :func:`terminal_problem`).
    x0 : (n,) array_like, optional
        Initial state, zero by default.
    dt : float
        Hold period in s, > 0. Default 0.05 (20 Hz).
    limits : optional
        R-50: degrees for :func:`r50lib.limits.to_bounds`, default eqs. (45)-(48); any
        other plant: ``(lower, upper)`` in its own units, e.g. ``(-1, 1)``.
    max_time : float
        Largest horizon searched, s, ``dt <= max_time``. Default 60.
    tolerance : float or (n,) array_like
        Terminal tolerance in each state's own unit, default :data:`TERMINAL_TOLERANCE`:
        for the R-50 0.01 ft of position, 0.01 ft/s of velocity, 0.01 rad (0.57 deg) of
        attitude and flapping, 0.01 rad/s of rate, jointly (Euclidean norm of the scaled
        miss). A horizon whose best miss lies between 0.9 and 1 tolerance may be decided
        either way (:func:`reach`).

    Returns
    -------
    MinimumTime
        ``feasible`` False (no trajectory) when no horizon up to ``max_time`` meets the
        terminal condition.

    Raises
    ------
    ValueError
        Naming the argument, before any work: NaN in ``target`` or ``x0``, a wrong
        shape, ``dt <= 0``, ``max_time < dt`` (or beyond 100,000 samples), a target
        that is not an admissible equilibrium.

    Warns
    -----
    r50lib.qp.ConvergenceWarning
        When a feasibility solve that decided "infeasible" stopped before its tolerance.

    Examples
    --------
    >>> import control
    >>> di = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])
    >>> sol = minimum_time(di, [1.0, 0.0], dt=0.05, limits=(-1, 1))
    >>> bool(abs(sol.t_min - 2.0) <= 0.05)
    True
    """
    start = time.perf_counter()
    tp = terminal_problem(plant, target, x0=x0, dt=dt, limits=limits, tolerance=tolerance)
    max_time = as_finite_float(max_time, "max_time", positive=True)
    longest = int(np.floor(max_time / tp.dt + 1e-9))
    if longest < 1 or longest > MAX_STEPS:
        raise ValueError(f"max_time must be in [dt, {MAX_STEPS} dt] = [{tp.dt:g}, "
                         f"{MAX_STEPS * tp.dt:g}] s, got {max_time:g}")
    searched: dict[int, float] = {}
    found: dict[int, np.ndarray] = {}
    failed = 0

    def feasible(steps: int) -> bool:
        nonlocal failed
        miss, u, converged = reach(tp, steps)
        searched[steps] = miss
        if miss <= 1.0:
            found[steps] = u
            return True
        failed += not converged
        return False

    low, high, steps = 0, None, 1
    while high is None:
        if feasible(steps):
            high = steps
        elif steps == longest:
            break
        else:
            low, steps = steps, min(2 * steps, longest)
    if high is None:
        return MinimumTime(feasible=False, t_min=float("nan"), t=None, x=None, u=None,
                           miss=float("nan"), problem=tp, searched=searched,
                           converged=failed == 0, solve_time=time.perf_counter() - start)
    while high - low > 1:
        mid = (low + high) // 2
        if feasible(mid):
            high = mid
        else:
            low = mid
    if failed:
        warnings.warn(f"bounded.minimum_time: {failed} feasibility solves stopped before their "
                      f"tolerance; the horizons they ruled out may be feasible",
                      qp.ConvergenceWarning, stacklevel=2)
    u = found[high]
    x = tp.propagate(u)
    return MinimumTime(feasible=True, t_min=high * tp.dt, t=tp.dt * np.arange(high + 1), x=x, u=u,
                       miss=tp.scaled_miss(x[-1]), problem=tp, searched=searched,
                       converged=failed == 0, solve_time=time.perf_counter() - start)


def to_waypoint(design: TrackingDesign, waypoint, duration=30.0, dt=0.05, limits=None,
                tol=1e-6) -> BoundedSolution:
    """A tracking design's bounded optimum (:func:`optimal`) from hover to a fixed waypoint.

    The paper's designs track a moving reference; held at one point (north, east,
    altitude in ft) from ``t = 0`` the reference becomes a waypoint, and the finite-
    horizon bounded optimum of eq. (44) over ``duration`` flies there from hover at the
    origin: the paper's answer to the question the three criteria of its concluding
    remarks ask, to set beside :func:`minimum_time` and :mod:`r50lib.waypoint`
    (:func:`r50lib.waypoint.arrival_time` reads when it gets there).

    Parameters
    ----------
    design : TrackingDesign
        E.g. the paper's Case 3 weights on the hover model.
    waypoint : (3,) array_like
        North, east, altitude, ft.
    duration : float
        s, ``dt <= duration``.
    dt, limits, tol
        As in :func:`optimal`.

    Returns
    -------
    BoundedSolution
    """
    waypoint = as_finite_array(waypoint, "waypoint", shape=(3,))
    duration = as_finite_float(duration, "duration", positive=True)
    dt = as_finite_float(dt, "dt", positive=True)
    if duration < dt:
        raise ValueError(f"duration must be at least dt = {dt:g} s, got {duration:g}")
    t = dt * np.arange(int(round(duration / dt)) + 1)
    ref = Reference(t=t, position=np.tile(waypoint, (t.size, 1)), velocity=np.zeros((t.size, 3)))
    return optimal(design, ref, dt=dt, limits=limits, tol=tol)

