"""Waypoint problems of the paper's concluding remarks: a terminal condition under eqs. (45)-(48).

The paper ends (Section 6) with three design criteria for the autonomous R-50: fly to a
waypoint in minimum time, bring the helicopter to a waypoint with minimum control
effort, and minimize the deviation of the final state from the waypoint (terminal
control). Each is a finite-horizon problem of the bounded kind of eqs. (45)-(56) with a
condition on the final state. The module holds one concept, the final state at a
waypoint (the plant sampled by zero-order hold), and the two criteria that are not a
search over the horizon; the first, :func:`r50lib.bounded.minimum_time`, searches with
:func:`reach` from here.

* :func:`terminal_problem` checks a plant, a target, a box and a tolerance once;
  :func:`with_position` gives the R-50 design model the position states a waypoint needs.
* :func:`reach` decides whether a horizon meets the terminal condition (criterion 1's
  building block).
* :func:`minimum_effort` -- criterion 2: the least input energy ``sum_k u_k' u_k dt``
  that meets the terminal condition in a given time, bounded; :func:`effort_curve` its
  trade-off against the time allowed.
* :func:`terminal_control` -- criterion 3: eq. (16) with a terminal weight ``H`` and no
  terminal constraint, unbounded through the Riccati differential equation (31) with
  ``K(t_f) = H`` (:func:`r50lib.riccati.riccati_ode`) and bounded through the
  structured solver's terminal cost; :func:`terminal_sweep` the final miss against ``H``.

All of it runs on the linear design model; the states are in the plant's units (ft,
ft/s, rad, rad/s for the R-50), the positions body-integrated (eq. 39), which near hover
with the heading at zero are the local axes of eq. (58) to first order.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from . import qp, riccati
from ._validation import as_finite_array, as_finite_float, as_instance, as_weight
from .digits import number
from .discretize import zoh
from .limits import to_bounds
from .model import INPUT_NAMES, STATE_NAMES
from .tracking import check_weights, position_augmented

if TYPE_CHECKING:
    import control

__all__ = ["POSITION_STATE_NAMES", "TERMINAL_TOLERANCE", "DECISION_BAND", "MAX_STEPS",
           "TerminalProblem", "with_position", "terminal_problem", "reach", "MinimumEffort",
           "minimum_effort", "effort_curve", "paper_weights", "TerminalControl",
           "TERMINAL_METHODS", "terminal_control", "terminal_sweep", "arrival_time"]

#: The position states :func:`with_position` puts before the 14 R-50 states (ft, z down):
#: the integrals of u, v, w of eq. (39), the ``z`` of :func:`r50lib.tracking.position_augmented`.
POSITION_STATE_NAMES = ("x_pos", "y_pos", "z_pos")
#: Default terminal tolerance of :func:`minimum_time`, in each state's own unit: the
#: final state is within it of the target in the Euclidean norm (module section below).
TERMINAL_TOLERANCE = 0.01
#: Share of the terminal condition's budget given to the input regularization of the
#: feasibility problem: a horizon is declared feasible when its best miss is at most
#: ``sqrt(1 - DECISION_BAND)`` (0.9) of the tolerance, never when it exceeds it.
DECISION_BAND = 0.19
#: Interior-point tolerance of the feasibility solves (KKT, :func:`r50lib.qp.solve`).
_REACH_TOL = 1e-8
_REACH_MAX_ITER = 200
#: Largest horizon accepted, in samples (:func:`r50lib.bounded.minimum_time` and here):
#: the memory and time of one solve stay small.
MAX_STEPS = 100_000


def _is_r50(plant) -> bool:
    """The plant is an R-50 design model (its 14 states and 4 inputs, by name)."""
    return (tuple(plant.state_labels) == STATE_NAMES
            and tuple(plant.input_labels) == INPUT_NAMES)


def _has_r50_inputs(plant) -> bool:
    return tuple(plant.input_labels) == INPUT_NAMES


def with_position(plant) -> control.StateSpace:
    """The plant a waypoint is defined for: the R-50 model with its position integrators.

    The design models of :func:`r50lib.model.r50` have no position states (the paper
    integrates the body velocities, eq. 39), so a waypoint "100 ft north" needs them
    added: ``z = [x_pos, y_pos, z_pos, u, v, ..., psi]`` with ``d/dt [x_pos, y_pos,
    z_pos] = [u, v, w]`` (:func:`r50lib.tracking.position_augmented`), z positive down.
    Near hover with the heading at zero the body axes are the local axes of eq. (58)
    to first order, so ``x_pos`` is north, ``y_pos`` east and ``-z_pos`` altitude in
    the linear model. Any other ``control.StateSpace`` (no R-50 state names) is returned
    unchanged: it is taken to carry the states its target names already.

    Parameters
    ----------
    plant : control.StateSpace

    Returns
    -------
    control.StateSpace
        17 states named ``POSITION_STATE_NAMES + STATE_NAMES`` for an R-50 model.

    Examples
    --------
    >>> from r50lib.model import r50
    >>> with_position(r50("hover")).nstates
    17
    """
    import control  # at first use: python-control takes seconds to import
    as_instance(plant, "plant", control.StateSpace, "a control.StateSpace (see r50lib.model.r50)")
    if not _is_r50(plant):
        return plant
    A, B = position_augmented(plant)
    names = POSITION_STATE_NAMES + STATE_NAMES
    return control.ss(A, B, np.eye(A.shape[0]), np.zeros((A.shape[0], B.shape[1])),
                      states=list(names), inputs=list(INPUT_NAMES), outputs=list(names),
                      name=f"{plant.name} with position")


@dataclass(frozen=True, repr=False)
class TerminalProblem:
    """A plant sampled by ZOH with its box and a terminal condition, checked once.

    Built by :func:`terminal_problem`; :func:`reach`, :func:`minimum_effort`, :func:`terminal_control` and
    :func:`r50lib.bounded.minimum_time` read it.

    Attributes
    ----------
    plant : control.StateSpace
        The plant with its position states (:func:`with_position`).
    Phi, Gamma : numpy.ndarray
        ZOH matrices at ``dt`` (:func:`r50lib.discretize.zoh`).
    dt : float
        s.
    x0, target : (n,) numpy.ndarray
        Initial and terminal state in the plant's units.
    lower, upper : (m,) numpy.ndarray
        Input box in the plant's units (rad for the R-50).
    tolerance : (n,) numpy.ndarray
        Terminal tolerance per state, > 0: the condition is
        ``|(x_N - target) / tolerance|_2 <= 1``.
    held : (m,) numpy.ndarray
        The input that holds the target (``A target + B held = 0``), strictly inside the
        box; zero for the R-50's waypoints (hover trim of the linear model).
    """

    plant: control.StateSpace
    Phi: np.ndarray
    Gamma: np.ndarray
    dt: float
    x0: np.ndarray
    target: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    tolerance: np.ndarray
    held: np.ndarray

    def __repr__(self) -> str:
        """One line: the plant, its sizes and the sample period."""
        n, m = self.Gamma.shape
        return f"TerminalProblem({self.plant.name}, {n} states, {m} inputs, dt {number(self.dt)} s)"

    @property
    def state_names(self) -> tuple[str, ...]:
        """The plant's state names."""
        return tuple(self.plant.state_labels)

    @property
    def input_names(self) -> tuple[str, ...]:
        """The plant's input names."""
        return tuple(self.plant.input_labels)

    def scaled_miss(self, x_final) -> float:
        """``|(x_N - target) / tolerance|_2``: at most 1 when the terminal condition holds."""
        return float(np.linalg.norm((np.asarray(x_final) - self.target) / self.tolerance))

    def propagate(self, u: np.ndarray) -> np.ndarray:
        """States ``x_0..x_N`` (N + 1, n) under the held inputs ``u`` (N, m), from ``x0``."""
        x = np.empty((u.shape[0] + 1, self.x0.size))
        x[0] = self.x0
        for k in range(u.shape[0]):
            x[k + 1] = self.Phi @ x[k] + self.Gamma @ u[k]
        return x


def _plant_box(plant, limits) -> tuple[np.ndarray, np.ndarray]:
    """The input box: degrees through eqs. (45)-(48) for the R-50, the plant's units else."""
    m = plant.ninputs
    if _has_r50_inputs(plant):
        return to_bounds(limits)
    if limits is None:
        raise ValueError("limits must be given for a plant other than the R-50: a pair "
                         "(lower, upper) in the plant's input units, e.g. (-1, 1)")
    try:
        lower, upper = limits
    except (TypeError, ValueError):
        raise ValueError(f"limits must be a pair (lower, upper), got {limits!r}") from None
    lower = np.broadcast_to(as_finite_array(lower, "limits lower"), (m,)).astype(float)
    upper = np.broadcast_to(as_finite_array(upper, "limits upper"), (m,)).astype(float)
    if np.any(lower >= upper):
        raise ValueError(f"limits must have lower < upper for every input, got "
                         f"lower={lower.tolist()}, upper={upper.tolist()}")
    return lower, upper


def terminal_problem(plant, target, x0=None, dt=0.05, limits=None,
                     tolerance=TERMINAL_TOLERANCE) -> TerminalProblem:
    """Check a terminal condition's arguments once, before any work.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous-time; an R-50 model gets its position states (:func:`with_position`).
    target : (n,) array_like
        The terminal state, an equality within ``tolerance``. For the R-50: the three
        position states at the waypoint (ft, z down) and every other state at hover trim
        (zero). It must be an equilibrium held by an input strictly inside the box
        (``A target + B u = 0``), which is what makes a waypoint a place to stay.
    x0 : (n,) array_like, optional
        Initial state; zero (hover at the origin for the R-50) by default.
    dt : float
        Hold period in s, > 0.
    limits : optional
        R-50: degrees for :func:`r50lib.limits.to_bounds` (default eqs. 45-48). Any other
        plant: a pair ``(lower, upper)`` in its input units (scalars or one per input).
    tolerance : float or (n,) array_like
        In each state's own unit (ft, ft/s, rad, rad/s for the R-50), > 0.

    Returns
    -------
    TerminalProblem

    Raises
    ------
    ValueError
        Naming the argument: NaN or a wrong shape, ``dt <= 0``, a box without the
        target's holding input strictly inside, a target that is not an equilibrium.
    """
    plant = with_position(plant)
    if not plant.isctime():
        raise ValueError("plant must be a continuous-time control.StateSpace")
    A, B = np.asarray(plant.A, float), np.asarray(plant.B, float)
    n, m = B.shape
    target = as_finite_array(target, "target", shape=(n,))
    x0 = np.zeros(n) if x0 is None else as_finite_array(x0, "x0", shape=(n,))
    dt = as_finite_float(dt, "dt", positive=True)
    tolerance = np.broadcast_to(as_finite_array(tolerance, "tolerance"), (n,)).astype(float)
    if np.any(tolerance <= 0):
        raise ValueError(f"tolerance must be > 0 for every state, got {tolerance.tolist()}")
    lower, upper = _plant_box(plant, limits)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    held, *_ = np.linalg.lstsq(B, -A @ target, rcond=None)
    scale = 1.0 + np.abs(A).max() * np.abs(target).max()
    if np.abs(A @ target + B @ held).max() > 1e-9 * scale:
        raise ValueError("target must be an equilibrium of the plant (A target + B u = 0 for "
                         "some input u): a waypoint with every state but the position at trim")
    if np.any(held <= lower) or np.any(held >= upper):
        raise ValueError(f"limits must hold the target's trim input {held.tolist()} strictly "
                         f"inside (lower={lower.tolist()}, upper={upper.tolist()})")
    Phi, Gamma = zoh(A, B, dt)
    return TerminalProblem(plant=plant, Phi=Phi, Gamma=Gamma, dt=dt, x0=x0, target=target,
                           lower=lower, upper=upper, tolerance=tolerance,
                           held=held)


def _miss_problem(tp: TerminalProblem, steps: int) -> tuple[qp.BoxLQ, np.ndarray, np.ndarray]:
    """The feasibility QP of horizon ``steps`` in inputs scaled to [-1, 1]: ``(problem, mid,
    half)`` with ``u = mid + half v``."""
    n, m = tp.Gamma.shape
    mid, half = 0.5 * (tp.lower + tp.upper), 0.5 * (tp.upper - tp.lower)
    c = float(np.min(tp.tolerance)) ** 2                 # keeps the terminal Hessian <= I
    W = c / tp.tolerance ** 2
    offset = None
    if np.any(mid != 0):
        offset = np.broadcast_to(tp.Gamma @ mid, (steps, n)).copy()
    problem = qp.BoxLQ(Phi=tp.Phi, Gamma=tp.Gamma * half, z0=tp.x0, Hz=np.zeros((n, n)),
                       hz=np.zeros((steps, n)), Hu=DECISION_BAND * c / (steps * m) * np.eye(m),
                       lower=-np.ones(m), upper=np.ones(m),
                       terminal=(np.diag(W), -W * tp.target), offset=offset)
    return problem, mid, half


def reach(tp: TerminalProblem, steps: int) -> tuple[float, np.ndarray, bool]:
    """The best terminal miss of a horizon: is the terminal condition feasible in N steps?

    Feasibility of a terminal equality under a box is a linear feasibility problem; the
    structured solver (:func:`r50lib.qp.solve`) has a terminal cost but no terminal
    constraint, so the miss is minimized instead, with the inputs scaled to
    ``v = (u - mid) / half`` in [-1, 1] and a small regularization:

    .. math::

        \\min_{|v_k|_\\infty \\le 1} \\; \\tfrac12 |s|^2 + \\frac{\\beta}{2 N m} \\sum_k |v_k|^2,
        \\qquad s = (x_N - x_{target}) / \\mathrm{tolerance},

    ``beta = DECISION_BAND``. The regularization is at most ``beta / 2``, so the solution's
    miss obeys ``|s|^2 <= |s*|^2 + beta`` with ``s*`` the best miss of any admissible
    input: the horizon is declared feasible when the solution's miss is at most 1
    (certified by its own trajectory, propagated here from ``x0``), which happens
    whenever ``|s*| <= sqrt(1 - beta) = 0.9``, and never when ``|s*| > 1``. Only a best
    miss between 0.9 and 1 tolerance may be decided either way. (A far larger terminal
    weight would shrink that band but leaves the solver's Newton matrices without a
    digit to spare.)

    Parameters
    ----------
    tp : TerminalProblem
    steps : int
        Horizon N >= 1.

    Returns
    -------
    miss : float
        The solution's scaled miss ``|s|`` (<= 1: feasible).
    u : (N, m) numpy.ndarray
        Its inputs, in the plant's units, inside the box.
    converged : bool
        The solve reached its tolerance (a feasible answer is certified either way).
    """
    problem, mid, half = _miss_problem(tp, int(steps))
    with threadpool_limits(limits=1, user_api="blas"), np.errstate(all="ignore"):
        sol = qp.solve(problem, tol=_REACH_TOL, max_iter=_REACH_MAX_ITER, warn=False)
    if not np.all(np.isfinite(sol.u)):
        return float("inf"), np.tile(mid, (int(steps), 1)), False
    u = np.clip(mid + half * sol.u, tp.lower, tp.upper)
    return tp.scaled_miss(tp.propagate(u)[-1]), u, bool(sol.converged)




def _horizon(t_f, dt: float, name: str = "t_f") -> int:
    """``t_f`` in samples, ``1 <= round(t_f / dt) <= MAX_STEPS``, or ValueError naming it."""
    t_f = as_finite_float(t_f, name, positive=True)
    steps = int(round(t_f / dt))
    if steps < 1 or steps > MAX_STEPS or abs(steps * dt - t_f) > 1e-6 * max(1.0, t_f):
        raise ValueError(f"{name} must be a multiple of dt = {dt:g} s between {dt:g} and "
                         f"{MAX_STEPS * dt:g} s, got {t_f:g}")
    return steps


# --- criterion 2: minimum effort -------------------------------------------------------

#: Bracket of the terminal multiplier searched by :func:`minimum_effort` (relative units).
_WEIGHT_RANGE = (1e-6, 1e10)
#: The search stops once the miss is within [1 - _MISS_BAND, 1] tolerance.
_MISS_BAND = 0.01
_EFFORT_MAX_SOLVES = 60


@dataclass(frozen=True, repr=False)
class MinimumEffort:
    """The least input energy that meets the terminal condition in ``t_f`` (:func:`minimum_effort`).

    Attributes
    ----------
    feasible : bool
        The terminal condition can be met in ``t_f``; otherwise ``t``, ``x``, ``u`` are None
        and ``effort`` is NaN.
    t_f : float
        s.
    t, x, u : numpy.ndarray or None
        Sample times, states (N + 1) and held inputs (N), in the plant's units.
    effort : float
        ``sum_k (u_k - held)' (u_k - held) dt`` (rad^2 s for the R-50).
    miss : float
        Scaled terminal miss (<= 1).
    weight : float
        The terminal condition's multiplier ``mu`` (relative units, see
        :func:`minimum_effort`): large near the minimum time.
    problem : TerminalProblem
    solves : int
        Structured solves spent on the search.
    """

    feasible: bool
    t_f: float
    t: np.ndarray | None
    x: np.ndarray | None
    u: np.ndarray | None
    effort: float
    miss: float
    weight: float
    problem: TerminalProblem
    solves: int

    def __repr__(self) -> str:
        """One line: the time allowed, the effort and the miss."""
        if not self.feasible:
            return f"MinimumEffort(infeasible in {number(self.t_f)} s)"
        return (f"MinimumEffort({number(self.t_f)} s, effort {number(self.effort)}, miss "
                f"{number(self.miss, 2)} tolerance)")


def _effort_problem(tp: TerminalProblem, steps: int, weight: float) -> tuple[qp.BoxLQ, float]:
    """``min (1 / E0) sum dt |u - held|^2 + weight c / 2 |s|^2`` with ``E0 = N dt sum half^2``
    (the largest effort of the box, so the first term is at most about 1): ``(problem, E0)``."""
    n, m = tp.Gamma.shape
    half = 0.5 * (tp.upper - tp.lower)
    E0 = steps * tp.dt * float(np.sum(half ** 2))
    c = float(np.min(tp.tolerance)) ** 2
    W = weight * c / tp.tolerance ** 2
    offset = None
    if np.any(tp.held != 0):
        offset = np.broadcast_to(tp.Gamma @ tp.held, (steps, n)).copy()
    problem = qp.BoxLQ(Phi=tp.Phi, Gamma=tp.Gamma, z0=tp.x0, Hz=np.zeros((n, n)),
                       hz=np.zeros((steps, n)), Hu=2.0 * tp.dt / E0 * np.eye(m),
                       lower=tp.lower - tp.held, upper=tp.upper - tp.held,
                       terminal=(np.diag(W), -W * tp.target), offset=offset)
    return problem, E0


def minimum_effort(plant, target, t_f, x0=None, dt=0.05, limits=None, *,
                   tolerance=TERMINAL_TOLERANCE) -> MinimumEffort:
    """Criterion 2 of the concluding remarks: reach the waypoint in ``t_f`` with least effort.

    Minimizes the input energy ``sum_k |u_k - held|^2 dt`` (eq. 44's input term alone,
    ``R = I``, about the target's holding input) over held inputs in the box of eqs.
    (45)-(48), subject to the terminal condition ``|(x_N - target) / tolerance|_2 <= 1``
    of :func:`r50lib.bounded.minimum_time`. The condition is a ball, so with its
    multiplier ``mu >= 0`` the optimum minimizes

    .. math::

        \\frac{1}{E_0} \\sum_k |u_k - u_{held}|^2 dt + \\frac{\\mu c}{2} |s|^2

    (``E_0`` the box's largest effort, ``c`` the smallest tolerance squared: scales that
    keep the structured solver's Newton matrices well conditioned) at the ``mu`` where
    ``|s| = 1`` -- or ``mu = 0`` when doing nothing already meets it. The miss falls as
    ``mu`` grows, so ``mu`` is found by bisection on its logarithm (each solve
    warm-started from the last); the search stops when ``|s|`` is within 1 % below 1.
    When the largest ``mu`` tried still misses, ``t_f`` is shorter than the minimum time
    (to the resolution of the search) and the result is infeasible.

    Parameters
    ----------
    plant, target, x0, dt, limits, tolerance
        As in :func:`r50lib.bounded.minimum_time`.
    t_f : float
        Time allowed, s, a multiple of ``dt``.

    Returns
    -------
    MinimumEffort

    Raises
    ------
    ValueError
        Naming the argument, before any work (see :func:`terminal_problem`; ``t_f`` not
        a positive multiple of ``dt``).

    Examples
    --------
    >>> import control
    >>> di = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])
    >>> sol = minimum_effort(di, [1.0, 0.0], t_f=4.0, limits=(-1, 1))
    >>> bool(0.17 < sol.effort <= 12 / 4.0 ** 3)   # continuous optimum 12 d^2 / T^3
    True
    """
    tp = terminal_problem(plant, target, x0=x0, dt=dt, limits=limits, tolerance=tolerance)
    steps = _horizon(t_f, tp.dt)
    solves = 0
    warm = None

    def solve(weight):
        nonlocal solves, warm
        problem, E0 = _effort_problem(tp, steps, weight)
        # A far too large multiplier can overflow inside the solver: that solve is then a
        # miss, not an answer (its states are not finite).
        with threadpool_limits(limits=1, user_api="blas"), np.errstate(all="ignore"):
            sol = qp.solve(problem, tol=_REACH_TOL, max_iter=_REACH_MAX_ITER, warm=warm, warn=False)
            if not sol.converged and warm is not None:
                sol = qp.solve(problem, tol=_REACH_TOL, max_iter=_REACH_MAX_ITER, warn=False)
        solves += 1
        warm = sol if sol.converged else None
        if not np.all(np.isfinite(sol.u)):
            return float("inf"), None
        u = np.clip(tp.held + sol.u, tp.lower, tp.upper)
        return tp.scaled_miss(tp.propagate(u)[-1]), u

    def result(u, miss, weight):
        x = tp.propagate(u)
        effort = float(np.sum((u - tp.held) ** 2) * tp.dt)
        return MinimumEffort(feasible=True, t_f=steps * tp.dt, t=tp.dt * np.arange(steps + 1), x=x,
                             u=u, effort=effort, miss=miss, weight=weight, problem=tp, solves=solves)

    free = tp.propagate(np.broadcast_to(tp.held, (steps, tp.held.size)).copy())
    if tp.scaled_miss(free[-1]) <= 1.0:
        return result(np.broadcast_to(tp.held, (steps, tp.held.size)).copy(),
                      tp.scaled_miss(free[-1]), 0.0)
    low, high = np.log(_WEIGHT_RANGE[0]), np.log(_WEIGHT_RANGE[1])
    best = None
    weight = 1.0
    # Bracket: grow mu by 100 until the miss is met.
    while True:
        miss, u = solve(weight)
        if miss <= 1.0:
            high, best = np.log(weight), (u, miss, weight)
            break
        low = np.log(weight)
        if weight >= _WEIGHT_RANGE[1]:
            return MinimumEffort(feasible=False, t_f=steps * tp.dt, t=None, x=None, u=None,
                                 effort=float("nan"), miss=miss, weight=weight, problem=tp,
                                 solves=solves)
        weight = min(weight * 100.0, _WEIGHT_RANGE[1])
    while best[1] < 1.0 - _MISS_BAND and solves < _EFFORT_MAX_SOLVES and high - low > 1e-6:
        weight = float(np.exp(0.5 * (low + high)))
        miss, u = solve(weight)
        if miss <= 1.0:
            high, best = np.log(weight), (u, miss, weight)
        else:
            low = np.log(weight)
    if best[1] < 1.0 - _MISS_BAND:
        warnings.warn(f"waypoint.minimum_effort: the terminal multiplier's search stopped at a "
                      f"miss of {best[1]:.3f} tolerance (not within {_MISS_BAND:.0%} of it); the "
                      f"effort is an upper bound", qp.ConvergenceWarning, stacklevel=2)
    return result(*best)


def effort_curve(plant, target, times, x0=None, dt=0.05, limits=None, *,
                 tolerance=TERMINAL_TOLERANCE) -> pd.DataFrame:
    """The trade-off of criterion 2: least effort against the time allowed (:func:`minimum_effort`).

    Parameters
    ----------
    plant, target, x0, dt, limits, tolerance
        As in :func:`minimum_effort`.
    times : sequence of float
        Times allowed, s, multiples of ``dt`` (e.g. from the minimum time upward).

    Returns
    -------
    pandas.DataFrame
        Indexed by ``t_f`` (s): ``feasible``, ``effort`` (the plant's input units squared
        times s), ``miss`` (tolerances), ``peak_<input>`` (largest ``|u - held|`` per
        input, in the plant's units), ``on_bound`` (share of samples with an input on a
        bound).
    """
    tp = terminal_problem(plant, target, x0=x0, dt=dt, limits=limits, tolerance=tolerance)
    times = as_finite_array(times, "times", ndim=1)
    if times.size == 0:
        raise ValueError("times must hold at least one time")
    for t_f in times:
        _horizon(t_f, tp.dt, "times")
    rows = []
    for t_f in times:
        sol = minimum_effort(tp.plant, tp.target, float(t_f), x0=tp.x0, dt=tp.dt,
                             limits=(tp.lower, tp.upper) if not _has_r50_inputs(tp.plant) else limits,
                             tolerance=tp.tolerance)
        row = {"t_f": sol.t_f, "feasible": sol.feasible, "effort": sol.effort, "miss": sol.miss}
        for j, name in enumerate(tp.input_names):
            row[f"peak_{name}"] = (float(np.max(np.abs(sol.u[:, j] - tp.held[j])))
                                   if sol.feasible else float("nan"))
        if sol.feasible:
            gap = 1e-3 * 0.5 * (tp.upper - tp.lower)
            on = (sol.u <= tp.lower + gap) | (sol.u >= tp.upper - gap)
            row["on_bound"] = float(np.mean(np.any(on, axis=1)))
        else:
            row["on_bound"] = float("nan")
        rows.append(row)
    return pd.DataFrame(rows).set_index("t_f")


# --- criterion 3: terminal control ------------------------------------------------------

#: Methods of :func:`terminal_control`.
TERMINAL_METHODS = ("riccati", "bounded")


def paper_weights(plant, eta, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (44)'s weights written on the waypoint plant's states, for a fixed waypoint.

    For a waypoint ``r`` the paper's error is ``e = eta (r - position)`` (eqs. 37-39), so
    its augmented state of eq. (41) is ``x_aug = M (z - target)`` with
    ``M = blockdiag(-eta I_3, I_14)`` on ``z = [position; x]`` (:func:`with_position`)
    and the cost ``x_aug' Q x_aug = (z - target)' M' Q M (z - target)``.

    Parameters
    ----------
    plant : control.StateSpace
        An R-50 model (with or without its position states).
    eta, Q, R
        As in :func:`r50lib.tracking.design` (scalars mean multiples of the identity).

    Returns
    -------
    Q_z : (17, 17) numpy.ndarray
        ``M' Q M``.
    R : (4, 4) numpy.ndarray

    Examples
    --------
    >>> from r50lib.model import r50
    >>> Qz, R = paper_weights(r50("hover"), eta=5, Q=1, R=1)      # the paper's Case 3
    >>> float(Qz[0, 0]), float(Qz[3, 3]), R.shape
    (25.0, 1.0, (4, 4))
    """
    plant = with_position(plant)
    if tuple(plant.state_labels) != POSITION_STATE_NAMES + STATE_NAMES:
        raise ValueError("plant must be an R-50 model (r50lib.model.r50), with or without its "
                         "position states")
    eta, Q, R = check_weights(eta, Q, R)
    M = np.eye(len(POSITION_STATE_NAMES) + len(STATE_NAMES))
    M[:3, :3] *= -eta
    return M.T @ Q @ M, R


@dataclass(frozen=True, repr=False)
class TerminalControl:
    """A finite-horizon flight with a terminal weight (:func:`terminal_control`).

    Attributes
    ----------
    method : {"riccati", "bounded"}
    t, x, u : numpy.ndarray
        Sample times (N + 1), states (N + 1, n) and held inputs (N, m), plant units.
    miss : float
        Scaled terminal miss ``|(x_N - target) / tolerance|_2``.
    position_miss : float
        ``|x_N - target|`` over the position states for the R-50 (ft); over all states
        otherwise.
    cost : float
        ``1/2 sum_k dt (xi_{k+1}' Q xi_{k+1} + w_k' R w_k) + 1/2 xi_N' H xi_N`` with
        ``xi = x - target``, ``w = u - held``: eq. (16) sampled.
    peak : (m,) numpy.ndarray
        Largest ``|u - held|`` per input.
    problem : TerminalProblem
    """

    method: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    miss: float
    position_miss: float
    cost: float
    peak: np.ndarray
    problem: TerminalProblem

    def __repr__(self) -> str:
        """One line: the method, the final miss and the peak input."""
        return (f"TerminalControl({self.method}, {number(self.t[-1])} s, final miss "
                f"{number(self.position_miss)}, peak |u| {number(self.peak.max())})")


def _cost(tp: TerminalProblem, Q, R, H, x, u) -> float:
    xi, w = x - tp.target, u - tp.held
    stage = np.sum(xi[1:] * (xi[1:] @ Q)) + np.sum(w * (w @ R))
    return float(0.5 * tp.dt * stage + 0.5 * xi[-1] @ H @ xi[-1])


def terminal_control(plant, target, t_f, Q, R, H, x0=None, dt=0.05, limits=None, *,
                     method: str = "bounded", tolerance=TERMINAL_TOLERANCE) -> TerminalControl:
    """Criterion 3 of the concluding remarks: a terminal weight and no terminal constraint.

    Minimizes eq. (16) for the deviation ``xi = x - target``, ``w = u - held``:

    .. math::

        J = \\tfrac12 \\xi(t_f)^T H \\xi(t_f)
            + \\tfrac12 \\int_0^{t_f} \\left(\\xi^T Q \\xi + w^T R w\\right) dt ,

    the final state pulled toward the waypoint by ``H`` only: the larger ``H``, the
    smaller the final miss (:func:`terminal_sweep`).

    * ``method="riccati"``: unbounded. The Riccati differential equation (31) is
      integrated backward from ``K(t_f) = H`` (:func:`r50lib.riccati.riccati_ode`,
      chapter 03), and the time-varying law ``w = -R^-1 B' K(t) xi`` of eq. (21) is
      applied at every sample and held (ZOH at ``dt``): the continuous optimum sampled,
      so choose ``dt`` well below the closed loop's fastest time constant.
    * ``method="bounded"``: under the box of eqs. (45)-(48), the same cost sampled (the
      state weighted after each hold, as in :func:`r50lib.bounded.optimal`), solved
      exactly on the ZOH grid by the structured solver with its terminal cost ``H``.

    Parameters
    ----------
    plant, target, x0, dt, limits, tolerance
        As in :func:`r50lib.bounded.minimum_time` (``tolerance`` only scales ``miss``).
    t_f : float
        Final time, s, a multiple of ``dt``.
    Q : (n, n) array_like
        Symmetric positive semi-definite state weight (:func:`paper_weights` gives the
        paper's on the R-50).
    R : (m, m) array_like
        Symmetric positive definite input weight.
    H : float, (n,) or (n, n) array_like
        Terminal weight, symmetric positive semi-definite (eq. 17); a scalar means
        ``H I``.
    method : {"riccati", "bounded"}

    Returns
    -------
    TerminalControl

    Raises
    ------
    ValueError
        Naming the argument, before any work.

    Examples
    --------
    >>> import control
    >>> di = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])
    >>> far = terminal_control(di, [1.0, 0.0], 4.0, Q=0, R=1, H=1, limits=(-1, 1))
    >>> near = terminal_control(di, [1.0, 0.0], 4.0, Q=0, R=1, H=1000, limits=(-1, 1))
    >>> bool(near.position_miss < far.position_miss / 100)
    True
    """
    tp = terminal_problem(plant, target, x0=x0, dt=dt, limits=limits, tolerance=tolerance)
    if method not in TERMINAL_METHODS:
        raise ValueError(f"method must be one of {list(TERMINAL_METHODS)}, got {method!r}")
    steps = _horizon(t_f, tp.dt)
    n, m = tp.Gamma.shape
    Q = as_weight(np.eye(n) * Q if np.ndim(Q) == 0 else Q, n, "Q", definite=False)
    R = as_weight(np.eye(m) * R if np.ndim(R) == 0 else R, m, "R", definite=True)
    H = as_weight(np.eye(n) * H if np.ndim(H) == 0 else H, n, "H", definite=False)
    t = tp.dt * np.arange(steps + 1)
    if method == "riccati":
        A, B = np.asarray(tp.plant.A, float), np.asarray(tp.plant.B, float)
        gains = riccati.riccati_ode(A, B, Q, R, H, t[-1], t_eval=t).gain(B, R)
        x = np.empty((steps + 1, n))
        u = np.empty((steps, m))
        x[0] = tp.x0
        for k in range(steps):
            u[k] = tp.held - gains[k] @ (x[k] - tp.target)
            x[k + 1] = tp.Phi @ x[k] + tp.Gamma @ u[k]
    else:
        offset = None
        if np.any(tp.held != 0):
            offset = np.broadcast_to(tp.Gamma @ tp.held, (steps, n)).copy()
        problem = qp.BoxLQ(Phi=tp.Phi, Gamma=tp.Gamma, z0=tp.x0, Hz=tp.dt * Q,
                           hz=np.broadcast_to(-tp.dt * Q @ tp.target, (steps, n)).copy(),
                           Hu=tp.dt * R, lower=tp.lower - tp.held, upper=tp.upper - tp.held,
                           terminal=(H, -H @ tp.target), offset=offset)
        with threadpool_limits(limits=1, user_api="blas"):
            sol = qp.solve(problem, tol=1e-8, max_iter=_REACH_MAX_ITER, warn=False)
        if not sol.converged:
            warnings.warn(f"waypoint.terminal_control: the bounded solve stopped at KKT residual "
                          f"{sol.residual:.1e}; the result is not the optimum",
                          qp.ConvergenceWarning, stacklevel=2)
        u = np.clip(tp.held + sol.u, tp.lower, tp.upper)
        x = tp.propagate(u)
    miss = x[-1] - tp.target
    position = miss[:3] if _is_position_plant(tp.plant) else miss
    return TerminalControl(method=method, t=t, x=x, u=u, miss=tp.scaled_miss(x[-1]),
                           position_miss=float(np.linalg.norm(position)), cost=_cost(tp, Q, R, H, x, u),
                           peak=np.max(np.abs(u - tp.held), axis=0), problem=tp)


def _is_position_plant(plant) -> bool:
    return tuple(plant.state_labels) == POSITION_STATE_NAMES + STATE_NAMES


def terminal_sweep(plant, target, t_f, Q, R, weights, x0=None, dt=0.05, limits=None, *,
                   methods=TERMINAL_METHODS, tolerance=TERMINAL_TOLERANCE) -> pd.DataFrame:
    """The final miss of criterion 3 against the terminal weight ``H = h I``.

    Parameters
    ----------
    plant, target, t_f, Q, R, x0, dt, limits, tolerance
        As in :func:`terminal_control`.
    weights : sequence of float
        The values ``h >= 0``.
    methods : sequence of {"riccati", "bounded"}

    Returns
    -------
    pandas.DataFrame
        Indexed by ``h``; per method ``<method>_miss`` (:attr:`TerminalControl.position_miss`,
        ft for the R-50), ``<method>_scaled`` (tolerances) and ``<method>_peak`` (largest
        ``|u - held|`` of any input, plant units).
    """
    weights = as_finite_array(weights, "weights", ndim=1)
    if weights.size == 0 or np.any(weights < 0):
        raise ValueError(f"weights must be a non-empty sequence of values >= 0, got {weights.tolist()}")
    for method in methods:
        if method not in TERMINAL_METHODS:
            raise ValueError(f"methods must be drawn from {list(TERMINAL_METHODS)}, got {method!r}")
    terminal_problem(plant, target, x0=x0, dt=dt, limits=limits, tolerance=tolerance)
    rows = []
    for h in weights:
        row = {"h": float(h)}
        for method in methods:
            run = terminal_control(plant, target, t_f, Q, R, float(h), x0=x0, dt=dt, limits=limits,
                                   method=method, tolerance=tolerance)
            row.update({f"{method}_miss": run.position_miss, f"{method}_scaled": run.miss,
                        f"{method}_peak": float(run.peak.max())})
        rows.append(row)
    return pd.DataFrame(rows).set_index("h")


def arrival_time(t, position, waypoint, within) -> float:
    """The first time after which a path stays within ``within`` of a waypoint.

    Parameters
    ----------
    t : (k,) array_like
        s.
    position : (k, 3) array_like
        ft, in the waypoint's frame.
    waypoint : (3,) array_like
        ft.
    within : float
        ft, > 0.

    Returns
    -------
    float
        s; NaN when the path is not within ``within`` at its end.

    Examples
    --------
    >>> arrival_time([0, 1, 2, 3], [[0, 0, 0], [2, 0, 0], [0.9, 0, 0], [1.0, 0, 0]], [1, 0, 0], 0.5)
    2.0
    """
    t = as_finite_array(t, "t", ndim=1)
    position = as_finite_array(position, "position", shape=(t.size, 3), finite=False)
    waypoint = as_finite_array(waypoint, "waypoint", shape=(3,))
    within = as_finite_float(within, "within", positive=True)
    far = ~(np.linalg.norm(position - waypoint, axis=1) <= within)
    if far[-1]:
        return float("nan")
    return float(t[0] if not far.any() else t[np.nonzero(far)[0].max() + 1])
