"""Exercises on the paper's derivation and design, with checks that say what went wrong.

Each exercise belongs to a chapter of the notebook series (02 the HJB derivation, 03 the
Riccati solution, 04 the tracking formulation, 06 the bounded control) and asks for one
thing a student can write in one cell: a sympy expression or matrix, a numpy array, a
number or a Python function. :func:`given` hands out what the exercise starts from (the
symbols, the matrices, the numbers), :func:`check` compares an answer with the reference
answer and returns a :class:`Result`:

* symbolic answers are equal when ``sympy.simplify`` of their difference is zero (matrices
  entry by entry), numeric answers within a tolerance, functions on a set of test inputs;
* a wrong answer that matches one of the exercise's **typical mistakes** (a transposed
  ``B``, a sign error in the cross term, a missing ``eta``, degrees instead of radians, the
  rows of eq. (42) as printed, eq. (25) with ``H``, the sign of the HJB equation, a clamp
  taken for the bounded optimum, ...) gets that mistake's hint; any other wrong answer the
  exercise's generic hint;
* ``None`` (the blank template, or a function stub that returns ``None``) is "not
  answered yet"; an answer of the wrong kind or shape fails with a message that says so.
  :func:`check` never raises on an answer.

:func:`solution` returns the reference answer, the same kind of object a student gives,
and :func:`mistakes` the typical wrong answers with their hints (the tests check that each
one is recognised). The module holds one concept, the exercises with their checks: one
table in which each exercise holds its prompt, what it gives, its reference, how an answer
is compared with it, and its typical mistakes.

>>> names()[:2]
('stationary_control', 'min_hamiltonian')
>>> check("hjb_sign", -1)
Result(name='hjb_sign', passed=True, message='correct')
>>> check("hjb_sign", 1).hint[:40]
'Erratum 11: the paper prints J_t* = min_'

Every function that takes an exercise's ``name`` (one of :func:`names`) refuses any other
with a ValueError that lists them.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

try:
    import sympy as sp
except ImportError as exc:  # only the notebooks (and the symbolic modules) need sympy
    raise ImportError("r50lib.exercises needs sympy, which comes with the notebooks extra: "
                      "pip install 'r50lib[notebooks]'") from exc

from ._validation import InputTypeError
from .derivation import augment_as_printed, riccati_rhs
from .digits import number
from .limits import PAPER_LIMITS_DEG, to_radians
from .model import INPUT_NAMES, STATE_NAMES, VELOCITY_INDEX, r50
from .riccati import care
from .tracking import augment, bryson

__all__ = ["Result", "Mistake", "CHAPTERS", "NOT_ANSWERED", "names", "chapter", "prompt", "given", "check",
           "solution", "mistakes"]

#: The chapters that have exercises, as their two-digit numbers.
CHAPTERS = ("02", "03", "04", "06")
#: What :func:`check` says about a blank answer.
NOT_ANSWERED = "not answered yet"


@dataclass(frozen=True)
class Result:
    """The verdict of :func:`check` on one answer.

    Attributes
    ----------
    name : str
        The exercise.
    passed : bool
        Whether the answer equals the reference answer.
    message : str
        What was found: ``"correct"``, ``"not answered yet"`` or what differs.
    hint : str
        Empty when passed; the hint of the mistake the answer matches, else the
        exercise's generic hint.
    """

    name: str
    passed: bool
    message: str
    hint: str = ""

    def __repr__(self) -> str:
        return f"Result(name={self.name!r}, passed={self.passed}, message={self.message!r})"

    def __str__(self) -> str:
        head = f"{self.name}: {'passed' if self.passed else 'not passed'} ({self.message})"
        if self.passed:
            return head
        return f"{head}\n" + textwrap.fill(self.hint, 76, initial_indent="hint: ", subsequent_indent="      ")


@dataclass(frozen=True)
class Mistake:
    """A typical wrong answer of an exercise and the hint :func:`check` gives for it.

    Attributes
    ----------
    label : str
        A few words naming the mistake.
    answer : object
        The wrong answer, the kind of object a student who makes the mistake gives.
    hint : str
        What :func:`check` says when an answer equals ``answer``.
    """

    label: str
    answer: Any
    hint: str


# --- how answers are compared --------------------------------------------------------------
# A comparison returns None when the answer equals the expected one, else what differs.


def _zero(expr) -> bool:
    """Whether ``expr`` simplifies to zero (a rational function by ``cancel``, which is
    exact and fast for it; anything else by ``simplify``)."""
    expr = sp.sympify(expr)
    if expr.is_rational_function():
        return sp.cancel(expr) == 0
    return sp.simplify(expr) == 0


def _symbolic(answer, expected) -> str | None:
    """Equal up to simplification; matrices entry by entry."""
    if isinstance(expected, sp.MatrixBase):
        if not isinstance(answer, sp.MatrixBase | list | tuple):
            return f"expected a sympy Matrix, got {type(answer).__name__}"
        answer = sp.Matrix(answer)
        if answer.shape != expected.shape:
            return f"expected a {expected.rows} x {expected.cols} matrix, got {answer.rows} x {answer.cols}"
        for (i, j), (a, b) in zip(np.ndindex(expected.shape), zip(answer, expected, strict=True),
                                  strict=True):
            if not _zero(a - b):
                return f"entry ({i}, {j}) differs"
        return None
    if isinstance(answer, sp.MatrixBase):
        answer = answer[0, 0] if answer.shape == (1, 1) else answer
    if not isinstance(answer, sp.Expr | int | float):
        return f"expected a sympy expression, got {type(answer).__name__}"
    return None if _zero(sp.sympify(answer) - expected) else "the expression differs"


def _numeric(rtol: float = 1e-6, atol: float = 1e-9) -> Callable[[Any, Any], str | None]:
    """Arrays (or a tuple of arrays) equal within ``rtol`` and ``atol``."""
    def compare(answer, expected) -> str | None:
        if isinstance(expected, tuple):
            if not isinstance(answer, tuple | list) or len(answer) != len(expected):
                return f"expected a tuple of {len(expected)} arrays"
            for k, (a, b) in enumerate(zip(answer, expected, strict=True)):
                problem = compare(a, b)
                if problem:
                    return f"item {k}: {problem}"
            return None
        try:
            a = np.asarray(answer, dtype=float)
        except (TypeError, ValueError):
            return f"expected numbers, got {type(answer).__name__}"
        b = np.asarray(expected, dtype=float)
        if a.shape != b.shape:
            return f"expected shape {b.shape}, got {a.shape}"
        if not np.all(np.isfinite(a)):
            return "the answer has a NaN or an infinity"
        if np.allclose(a, b, rtol=rtol, atol=atol):
            return None
        worst = int(np.argmax(np.abs(a - b) - rtol * np.abs(b)))
        index = tuple(int(i) for i in np.unravel_index(worst, b.shape))
        where = f" at index {index[0] if len(index) == 1 else index}" if b.ndim else ""
        return f"differs{where}: {number(a.flat[worst])} instead of {number(b.flat[worst])}"
    return compare


def _poles(answer, expected) -> str | None:
    """The same set of complex numbers (any order), within 1e-6."""
    try:
        a = np.sort_complex(np.asarray(answer, dtype=complex).ravel())
    except (TypeError, ValueError):
        return f"expected numbers, got {type(answer).__name__}"
    b = np.sort_complex(np.asarray(expected, dtype=complex).ravel())
    if a.shape != b.shape:
        return f"expected {b.size} poles, got {a.size}"
    # Sorting complex numbers is fragile at ties; match each expected pole to the nearest.
    if all(np.min(np.abs(a - p)) < 1e-6 for p in b) and all(np.min(np.abs(b - p)) < 1e-6 for p in a):
        return None
    return "the poles differ"


def _function(probes: tuple[tuple, ...]) -> Callable[[Any, Any], str | None]:
    """A function that returns what the reference returns on every probe's arguments."""
    def compare(answer, expected) -> str | None:
        if not callable(answer):
            return f"expected a function, got {type(answer).__name__}"
        for args in probes:
            try:
                out = answer(*(np.array(a, dtype=float) for a in args))
            except Exception as exc:  # a student's function may fail in any way
                return f"the function raised {type(exc).__name__}: {exc}"
            problem = _numeric()(out, expected(*(np.array(a, dtype=float) for a in args)))
            if problem:
                shown = ", ".join(str(np.round(np.asarray(a, float), 4).tolist()) for a in args)
                return f"on ({shown}): {problem}"
        return None
    return compare


def _blank(answer, probes) -> bool:
    """Whether ``answer`` is the blank template: None, or a stub returning None."""
    if answer is None:
        return True
    if probes and callable(answer):
        try:
            return answer(*(np.array(a, dtype=float) for a in probes[0])) is None
        except Exception:  # a failing function is not blank; compare() reports it
            return False
    return False


# --- the exercises -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Exercise:
    chapter: str
    prompt: str
    given: Callable[[], dict]
    reference: Callable[[dict], Any]
    compare: Callable[[Any, Any], str | None]
    hint: str
    mistakes: tuple[tuple[str, Callable[[dict], Any], str], ...]
    probes: tuple[tuple, ...] = ()


def _matrices(prefix: str, rows: int, cols: int) -> sp.Matrix:
    return sp.Matrix(rows, cols, lambda i, j: sp.Symbol(f"{prefix}{i + 1}{j + 1}", real=True))


def _symmetric(prefix: str, n: int) -> sp.Matrix:
    return sp.Matrix(n, n, lambda i, j: sp.Symbol(f"{prefix}{min(i, j) + 1}{max(i, j) + 1}", real=True))


def _regulator() -> dict:
    """A 2-state, 2-input regulator with symbolic entries (inputs coupled, so B' and B differ)."""
    return {"x": _matrices("x", 2, 1), "lam": _matrices("lambda", 2, 1), "A": _matrices("a", 2, 2),
            "B": _matrices("b", 2, 2), "Q": _symmetric("q", 2), "R": _symmetric("r", 2),
            "K": _symmetric("k", 2), "H": _symmetric("h", 2)}


def _min_hamiltonian(g, cross):
    x, lam, A, B, Q, R = (g[k] for k in ("x", "lam", "A", "B", "Q", "R"))
    return (x.T * Q * x / 2 + lam.T * A * x + cross * lam.T * B * R.inv() * B.T * lam)[0, 0]


def _double_integrator() -> dict:
    q1, q2, r = sp.symbols("q1 q2 r", positive=True)
    return {"q1": q1, "q2": q2, "r": r, "A": sp.Matrix([[0, 1], [0, 0]]), "B": sp.Matrix([0, 1]),
            "Q": sp.diag(q1, q2), "R": sp.Matrix([[r]])}


def _di_are(g, p12_sign=1, p22_sign=1, r=None):
    r = g["r"] if r is None else r
    p12 = p12_sign * sp.sqrt(g["q1"] * r)
    p22 = p22_sign * sp.sqrt(r * (g["q2"] + 2 * p12))
    return sp.Matrix([[p12 * p22 / r, p12], [p12, p22]])


def _di_numbers() -> dict:
    return {"A": np.array([[0.0, 1.0], [0.0, 0.0]]), "B": np.array([[0.0], [1.0]]),
            "Q": np.eye(2), "R": np.eye(1)}


def _di_poles(g, p22_sign=1, feedback=-1):
    K = np.array([[1.0, p22_sign * np.sqrt(3.0)]])
    return np.linalg.eigvals(g["A"] + feedback * g["B"] @ K)


def _hover() -> dict:
    plant = r50("hover")
    return {"plant": plant, "A": np.asarray(plant.A, float), "B": np.asarray(plant.B, float),
            "eta": 2.0, "STATE_NAMES": STATE_NAMES}


def _augmented(g, rows=VELOCITY_INDEX, gain=-1.0, b_on_top=False):
    A, B, eta = g["A"], g["B"], g["eta"]
    A_aug = np.zeros((17, 17))
    A_aug[range(3), [3 + k for k in rows]] = gain * eta
    A_aug[3:, 3:] = A
    zeros = np.zeros((3, 4))
    return A_aug, (np.vstack([B, zeros]) if b_on_top else np.vstack([zeros, B]))


def _selector(rows) -> np.ndarray:
    S = np.zeros((3, 14))
    S[range(3), list(rows)] = 1.0
    return S


def _integrator_poles(eta, closed=True):
    A = np.array([[0.0, -eta], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    if not closed:
        return np.linalg.eigvals(A)
    P = care(A, B, np.eye(2), np.eye(1))
    return np.linalg.eigvals(A - B @ (B.T @ P))


def _bryson_given() -> dict:
    return {"eta": 0.5, "max_position_error_ft": 10.0,
            "max_state": {"u": 5.0, "v": 5.0, "w": 2.0, "psi": 0.5},
            "max_input_deg": dict(PAPER_LIMITS_DEG)}


def _bryson(g, eta=None, input_scale=1.0, squared=True):
    """Bryson's weights of :func:`r50lib.tracking.bryson`; ``input_scale`` multiplies the
    input maxima (180/pi: in degrees), ``squared=False`` takes 1/x_max for 1/x_max^2."""
    eta = g["eta"] if eta is None else eta
    Q, R = bryson(eta, g["max_position_error_ft"], g["max_state"], g["max_input_deg"])
    R = R / input_scale**2
    return (Q, R) if squared else (np.sqrt(Q), np.sqrt(R))


def _sat(u, lower, upper):
    return np.minimum(np.maximum(u, lower), upper)


_SAT_PROBES = (
    ([0.1, -0.3, 0.5, -0.05], [-0.0873, -0.0873, -0.384, -0.1745], [0.0873, 0.0873, 0.384, 0.1745]),
    ([0.02, -0.2, 0.0, 0.3], [-0.05, -0.1, -0.2, -0.1], [0.1, 0.05, 0.3, 0.2]),
    ([-1.0, 1.0], [-0.5, -2.0], [2.0, 0.5]),
)


def _box_given() -> dict:
    return {"R": np.array([[2.0, 1.0], [1.0, 2.0]]), "g": np.array([-4.0, -1.0]),
            "lower": np.array([-1.0, -1.0]), "upper": np.array([1.0, 1.0])}


def _box_unbounded(g):
    return -np.linalg.solve(g["R"], g["g"])


_HJB_HINT = ("Erratum 11: the paper prints J_t* = min_u H (eqs. 23 and 28), but the cost-to-go "
             "decreases along time: with J*(x, t) = min of the cost from t on, J* = L dt + J*(x + dx, "
             "t + dt) gives 0 = L + J_x* f + J_t*, i.e. -J_t* = min_u H.")
_CLAMP_HINT = ("This is the clamp of the unbounded minimizer (eqs. 55-56), not the minimizer over "
               "the box: with a coupled R eq. (52) does not split into eq. (54) per input, and "
               "moving one input onto its bound changes the best value of the other. Minimize "
               "over the box (the KKT conditions, or scipy.optimize.minimize with bounds).")

_EXERCISES: dict[str, _Exercise] = {
    # --- chapter 02: the HJB derivation ---------------------------------------------------
    "stationary_control": _Exercise(
        chapter="02",
        prompt="From the Hamiltonian of eq. (19), H = 1/2 x'Qx + 1/2 u'Ru + lambda'(Ax + Bu), "
               "find the control that makes dH/du = 0 (eq. 21) for the 2-state, 2-input system of "
               "given(): a 2 x 1 sympy Matrix in lam, B and R (R symmetric).",
        given=_regulator,
        reference=lambda g: -g["R"].inv() * g["B"].T * g["lam"],
        compare=_symbolic,
        hint="dH/du = R u + B' lambda (eq. 20, R symmetric); set it to zero and solve for u.",
        mistakes=(
            ("sign", lambda g: g["R"].inv() * g["B"].T * g["lam"],
             "Sign error: R u + B' lambda = 0 gives u = -R^-1 B' lambda."),
            ("B not transposed", lambda g: -g["R"].inv() * g["B"] * g["lam"],
             "A transposed B: the gradient of lambda' B u with respect to u is B' lambda, not B lambda."),
            ("R^-1 on the wrong side", lambda g: -g["B"].T * g["R"].inv() * g["lam"],
             "R^-1 multiplies from the left: R u = -B' lambda, so u = -R^-1 (B' lambda)."),
            ("R^-1 missing", lambda g: -g["B"].T * g["lam"],
             "R^-1 is missing: solve R u = -B' lambda for u."),
        ),
    ),
    "min_hamiltonian": _Exercise(
        chapter="02",
        prompt="Substitute the stationary control u* = -R^-1 B' lambda (eq. 21) into the "
               "Hamiltonian of eq. (19): give min_u H as a sympy expression in x, lam, A, B, Q, R "
               "of given() (the right-hand side of eq. 23 with J_x*' = lambda).",
        given=_regulator,
        reference=lambda g: _min_hamiltonian(g, -sp.Rational(1, 2)),
        compare=_symbolic,
        hint="Expand 1/2 u*'Ru* and lambda'Bu* separately, then add them to 1/2 x'Qx + lambda'Ax.",
        mistakes=(
            ("sign of the cross term", lambda g: _min_hamiltonian(g, sp.Rational(1, 2)),
             "A sign error in the cross term: 1/2 u*'Ru* = +1/2 lambda'BR^-1B'lambda but "
             "lambda'Bu* = -lambda'BR^-1B'lambda; together -1/2 lambda'BR^-1B'lambda."),
            ("u'Ru dropped", lambda g: _min_hamiltonian(g, -1),
             "The control cost 1/2 u*'Ru* = +1/2 lambda'BR^-1B'lambda is missing."),
        ),
    ),
    "riccati_ode": _Exercise(
        chapter="02",
        prompt="With the quadratic value function J* = 1/2 x'K(t)x (eq. 25, corrected), "
               "J_x* = x'K and J_t* = 1/2 x' dK/dt x, the HJB equation -J_t* = min_u H holds for "
               "every x. Give dK/dt as a 2 x 2 sympy Matrix in K, A, B, Q, R of given() "
               "(eqs. 28-31).",
        given=_regulator,
        reference=lambda g: -riccati_rhs(g["A"], g["B"], g["Q"], g["R"], g["K"]),
        compare=_symbolic,
        hint="Write both sides as quadratic forms in x, symmetrize x'KAx as in eq. (29), and "
             "compare the matrices: -dK/dt = Q + KA + A'K - KBR^-1B'K (eq. 31).",
        mistakes=(
            ("HJB sign as printed", lambda g: riccati_rhs(g["A"], g["B"], g["Q"], g["R"], g["K"]),
             _HJB_HINT + " Read as printed, dK/dt comes out with the wrong sign."),
            ("H instead of K(t)", lambda g: -riccati_rhs(g["A"], g["B"], g["Q"], g["R"], g["H"]),
             "Eq. (25) is misprinted with H (erratum 2): the ansatz is J* = 1/2 x'K(t)x with a "
             "time-varying K; the terminal weight H is only its final value K(t_f) = H."),
            ("sign of the cross term", lambda g: -(g["Q"] + g["K"] * g["A"] + g["A"].T * g["K"]
                                                  + g["K"] * g["B"] * g["R"].inv() * g["B"].T * g["K"]),
             "A sign error in the cross term: min_u H contains -1/2 x'KBR^-1B'Kx (see min_hamiltonian)."),
            ("not symmetrized", lambda g: -(g["Q"] + 2 * g["K"] * g["A"]
                                           - g["K"] * g["B"] * g["R"].inv() * g["B"].T * g["K"]),
             "x'KAx is a scalar, so it equals 1/2 x'(KA + A'K)x (eq. 29); 2KA is not symmetric "
             "and is not the matrix of the quadratic form."),
        ),
    ),
    "hjb_sign": _Exercise(
        chapter="02",
        prompt="The HJB equation reads s J_t* = min_u H(x, u, J_x*, t) (eq. 23). Give the sign s "
               "(the integer 1 or -1).",
        given=dict,
        reference=lambda g: -1,
        compare=_numeric(rtol=0.0, atol=0.0),
        hint="Write the principle of optimality over a short step dt and expand J*(x + dx, t + dt).",
        mistakes=(("as printed", lambda g: 1, _HJB_HINT),),
    ),
    # --- chapter 03: the Riccati solution -------------------------------------------------
    "are_double_integrator": _Exercise(
        chapter="03",
        prompt="Solve the ARE of eq. (32), 0 = Q + PA + A'P - PBR^-1B'P, by hand for the double "
               "integrator of given() (A = [[0, 1], [0, 0]], B = [0, 1]', Q = diag(q1, q2), R = r, "
               "positive symbols): give the stabilizing P as a 2 x 2 sympy Matrix.",
        given=_double_integrator,
        reference=_di_are,
        compare=_symbolic,
        hint="Write the three equations of the entries (1,1), (1,2), (2,2): the first gives p12, "
             "the last p22, the middle p11; pick the roots that make P positive definite, and "
             "substitute your P back into eq. (32) to see that it solves it.",
        mistakes=(
            ("negative p12", lambda g: _di_are(g, p12_sign=-1),
             "You took p12 = -sqrt(q1 r): that solves the ARE but P is not positive definite and "
             "A - BK has an unstable pole. The stabilizing solution is the positive definite one."),
            ("negative p22", lambda g: _di_are(g, p22_sign=-1),
             "You took the negative root for p22: P is then not positive definite and the closed "
             "loop is unstable. The stabilizing solution is the positive definite one."),
            ("r = 1", lambda g: _di_are(g, r=1),
             "R = r is missing: the term PBR^-1B'P carries 1/r (did you set r = 1?)."),
        ),
    ),
    "lqr_gain": _Exercise(
        chapter="03",
        prompt="The gain of eq. (33) for the double integrator: with the P of "
               "are_double_integrator (solution('are_double_integrator')), give K = R^-1 B'P as a "
               "sympy Matrix in q1, q2, r (the law is u = -K x).",
        given=lambda: {**_double_integrator(), "P": _di_are(_double_integrator())},
        reference=lambda g: g["R"].inv() * g["B"].T * g["P"],
        compare=_symbolic,
        hint="K has one row per input and one column per state: (1 x 1)(1 x 2)(2 x 2).",
        mistakes=(
            ("transposed", lambda g: (g["R"].inv() * g["B"].T * g["P"]).T,
             "A transposed B: K = R^-1 B'P is 1 x 2 (m x n); P B R^-1 is its transpose."),
            ("sign", lambda g: -g["R"].inv() * g["B"].T * g["P"],
             "The minus sign belongs to the law u = -Kx; K itself is R^-1 B'P."),
            ("R^-1 missing", lambda g: g["B"].T * g["P"],
             "R^-1 is missing: K = R^-1 B'P (eq. 33)."),
        ),
    ),
    "closed_loop_poles": _Exercise(
        chapter="03",
        prompt="For the double integrator with q1 = q2 = r = 1 (given(): numpy A, B, Q, R), give "
               "the poles of the LQR loop of eq. (33), x_dot = (A - BK)x as a numpy array (any order).",
        given=_di_numbers,
        reference=_di_poles,
        compare=_poles,
        hint="P = [[sqrt(3), 1], [1, sqrt(3)]] at q1 = q2 = r = 1 (are_double_integrator); "
             "K = R^-1 B'P; then numpy.linalg.eigvals(A - B @ K).",
        mistakes=(
            ("the other ARE root", lambda g: _di_poles(g, p22_sign=-1),
             "These poles have a positive real part: they belong to an ARE solution that is not "
             "positive definite (p22 < 0). The stabilizing solution is the positive definite one."),
            ("A + BK", lambda g: _di_poles(g, feedback=1),
             "These are the poles of A + BK: the law is u = -Kx, so the loop is A - BK."),
            ("open loop", lambda g: np.linalg.eigvals(g["A"]),
             "These are the poles of A alone (open loop); close the loop with u = -Kx."),
        ),
    ),
    # --- chapter 04: the tracking formulation ---------------------------------------------
    "augmented_matrices": _Exercise(
        chapter="04",
        prompt="Build A_aug (17 x 17) and B_aug (17 x 4) of eqs. (40)-(43) for the R-50 at hover "
               "(given(): A, B, eta = 2, STATE_NAMES), x_aug = [e_x, e_y, e_z, x] and "
               "e_dot = -eta [x_dot, y_dot, z_dot] (eqs. 37-39). Answer the pair (A_aug, B_aug).",
        given=_hover,
        reference=lambda g: augment(g["plant"], g["eta"]),
        compare=_numeric(),
        hint="The first three rows of A_aug are the error rows: -eta on the columns of the "
             "velocities (3 + the index of each velocity in STATE_NAMES); below them A; B_aug = [0; B].",
        mistakes=(
            ("eq. (42) as printed", lambda g: augment_as_printed(g["plant"], g["eta"]),
             "Eq. (42) is misprinted (erratum 1): -eta I_3 sits on u, v, p there, but "
             "x_dot = u, y_dot = v, z_dot = w (eq. 39), so the error rows select u, v and w."),
            ("eta missing", lambda g: _augmented({**g, "eta": 1.0}),
             "eta is missing: the error rows carry -eta, not -1 (e = eta (r - position))."),
            ("sign of eta", lambda g: _augmented(g, gain=1.0),
             "Sign error: e = eta (r - position), so e_dot = -eta [u, v, w] for a constant reference."),
            ("B at the top", lambda g: _augmented(g, b_on_top=True),
             "The error states have no direct input: B_aug = [0_3x4; B], the zeros on top."),
        ),
    ),
    "velocity_selector": _Exercise(
        chapter="04",
        prompt="Give the 3 x 14 matrix S of e_dot = -eta S x (eqs. 38-39): row k has a 1 in the "
               "column of the state that is the rate of the k-th position (x, y, z); the states "
               "are in the order of STATE_NAMES (given()).",
        given=lambda: {"STATE_NAMES": STATE_NAMES},
        reference=lambda g: _selector(VELOCITY_INDEX),
        compare=_numeric(),
        hint="x_dot = u, y_dot = v, z_dot = w (eq. 39): find u, v, w in STATE_NAMES.",
        mistakes=(
            ("u, v, p", lambda g: _selector((0, 1, 2)),
             "You selected u, v, p, as eq. (42) prints it (erratum 1); z_dot = w, the ninth state."),
            ("off by one", lambda g: _selector((1, 2, 9)),
             "Off by one: the paper counts from 1 (u, v, w are states 1, 2, 9); Python counts "
             "from 0 (indices 0, 1, 8)."),
        ),
    ),
    "integrator_poles_eta": _Exercise(
        chapter="04",
        prompt="The heave axis in miniature: a plant x_dot = u (x a velocity) with the error "
               "e_dot = -eta x (eq. 38), state [e, x], Q = I_2, R = 1 (eq. 44). Predict the "
               "closed-loop poles of the LQR for eta = 2 (a numpy array, any order).",
        given=lambda: {"eta": 2.0, "Q": np.eye(2), "R": np.eye(1)},
        reference=lambda g: _integrator_poles(g["eta"]),
        compare=_poles,
        hint="A_aug = [[0, -eta], [0, 0]], B_aug = [0, 1]'; solve the ARE (by hand as for the "
             "double integrator, or r50lib.riccati.care) and take the eigenvalues of A - BK.",
        mistakes=(
            ("eta missing", lambda g: _integrator_poles(1.0),
             "These are the poles for eta = 1: eta is missing from A_aug."),
            ("open loop", lambda g: _integrator_poles(g["eta"], closed=False),
             "These are the open-loop poles (A_aug alone); close the loop with u = -Kx."),
        ),
    ),
    "bryson_weights": _Exercise(
        chapter="04",
        prompt="Choose Bryson weights for eq. (44): Q_ii = 1/x_i,max^2, R_jj = 1/u_j,max^2 (each "
               "term 1 at its limit). given(): eta, an acceptable position error in ft (x, y, z), "
               "acceptable states (ft/s, rad; others unweighted) and the input limits of "
               "eqs. (45)-(48) in degrees. Answer the pair (Q 17 x 17, R 4 x 4), Q for "
               "x_aug = [e, x] of eq. (41), R in 1/rad^2.",
        given=_bryson_given,
        reference=_bryson,
        compare=_numeric(),
        hint="The error state is e = eta (r - position), so its acceptable value is eta times the "
             "position error; an unweighted state has Q_ii = 0; the code works in radians.",
        mistakes=(
            ("eta missing", lambda g: _bryson(g, eta=1.0),
             "eta is missing: the error state is e = eta (r - position), so an acceptable position "
             "error d gives Q_ii = 1/(eta d)^2."),
            ("degrees", lambda g: _bryson(g, input_scale=180.0 / np.pi),
             "Degrees instead of radians: R_jj = 1/u_j,max^2 with u_j,max in rad (numpy.deg2rad)."),
            ("not squared", lambda g: _bryson(g, squared=False),
             "Q_ii = 1/x_i,max^2: the maxima are squared (each term of the cost is a square)."),
        ),
    ),
    # --- chapter 06: the bounded control --------------------------------------------------
    "limits_radians": _Exercise(
        chapter="06",
        prompt="Eqs. (45)-(48) bound the inputs by 5, 5, 22 and 10 degrees (delta_lat, delta_lon, "
               "delta_ped, delta_col). Give the half-widths M of eq. (56) in radians, a numpy "
               "array in the order of INPUT_NAMES (given()).",
        given=lambda: {"INPUT_NAMES": INPUT_NAMES, "limits_deg": dict(PAPER_LIMITS_DEG)},
        reference=lambda g: to_radians(g["limits_deg"]),
        compare=_numeric(),
        hint="Each input's half-width in degrees times pi/180, in the order of INPUT_NAMES.",
        mistakes=(
            ("degrees", lambda g: np.array([g["limits_deg"][k] for k in INPUT_NAMES]),
             "Degrees instead of radians: multiply by pi/180 (numpy.deg2rad); the code works in rad."),
            ("order", lambda g: to_radians([5.0, 5.0, 10.0, 22.0]),
             "The order: INPUT_NAMES is delta_lat, delta_lon, delta_ped, delta_col (pedal before "
             "collective)."),
            ("full width", lambda g: 2 * to_radians(g["limits_deg"]),
             "M is the half-width: -M <= delta <= M, not the full range 2M."),
        ),
    ),
    "saturation": _Exercise(
        chapter="06",
        prompt="Write the saturation of eq. (56): a function sat(u, lower, upper) of numpy arrays "
               "that returns each u_i clipped to [lower_i, upper_i] (lower = -M^-, upper = M^+, "
               "not necessarily symmetric).",
        given=dict,
        reference=lambda g: _sat,
        compare=_function(_SAT_PROBES),
        probes=_SAT_PROBES,
        hint="Each input on its own: u_i below lower_i becomes lower_i, above upper_i becomes "
             "upper_i, otherwise unchanged (numpy.minimum / numpy.maximum, or numpy.clip).",
        mistakes=(
            ("symmetric bounds", lambda g: lambda u, lower, upper: np.clip(u, -upper, upper),
             "Eq. (56) has two bounds, M^- and M^+: use lower as well, the box need not be symmetric."),
            ("no clipping", lambda g: lambda u, lower, upper: u,
             "The function returns u unchanged: the inputs outside the box must be clipped."),
            ("scaled vector", lambda g: lambda u, lower, upper: u * min(
                1.0, float(np.min(np.where(u > 0, upper, -lower) / np.maximum(np.abs(u), 1e-300)))),
             "You scaled the whole vector down; eq. (56) clips each input on its own."),
            ("min and max swapped", lambda g: lambda u, lower, upper: np.maximum(np.minimum(u, lower), upper),
             "min and max are swapped: clip from above with min(u, upper), then from below with "
             "max(., lower)."),
        ),
    ),
    "box_minimizer": _Exercise(
        chapter="06",
        prompt="Eq. (52) minimizes the input terms of the Hamiltonian, 1/2 u'Ru + p'Bu, over the "
               "box of eqs. (45)-(48); eqs. (53)-(56) split it into one clamp per input, which "
               "needs R diagonal. For a coupled R (given(): R, g = B'p, the box lower <= u <= "
               "upper) give the minimizer of 1/2 u'Ru + g'u over the box (a numpy array). Is it "
               "the clamp of the unbounded minimizer -R^-1 g?",
        given=_box_given,
        reference=lambda g: np.array([1.0, 0.0]),
        compare=_numeric(atol=1e-6),
        hint="At the box minimizer every free input has zero gradient (R u + g)_i = 0, and an input "
             "on its upper (lower) bound has a gradient <= 0 (>= 0). Try each input on or off its bound.",
        mistakes=(
            ("clamp", lambda g: _sat(_box_unbounded(g), g["lower"], g["upper"]), _CLAMP_HINT),
            ("unbounded", _box_unbounded,
             "This is the unbounded minimizer -R^-1 g: it lies outside the box."),
        ),
    ),
    "switching_time": _Exercise(
        chapter="06",
        prompt="A scalar bounded problem (eqs. 44-56 with one state and one input): x_dot = u, "
               "|u| <= 1, J = 1/2 int_0^inf (x^2 + u^2) dt, x(0) = 3 (given()). The bounded "
               "optimum is u = -1 up to a switching time t_s and then the LQR law u = -x (with "
               "this problem, the clamp of -Kx is the bounded optimum). Give t_s in s (a float).",
        given=lambda: {"x0": 3.0, "bound": 1.0},
        reference=lambda g: g["x0"] - g["bound"],
        compare=_numeric(rtol=1e-3),
        hint="The ARE of this problem gives K = 1, so the LQR law is u = -x; the saturated phase "
             "ends where -Kx enters the box, |x| = 1, and x falls at the rate |u| = 1 until then.",
        mistakes=(
            ("x = 0", lambda g: g["x0"],
             "The bang phase ends where the LQR law -Kx enters the box (|x| = 1), not at x = 0."),
            ("unbounded trajectory", lambda g: float(np.log(g["x0"] / g["bound"])),
             "ln 3 is when the unbounded LQR trajectory x = 3 exp(-t) reaches |u| = 1; while the "
             "input is saturated, x falls at the rate 1, not exponentially."),
        ),
    ),
}


def names() -> tuple[str, ...]:
    """The exercises, chapter by chapter, in the order the notebooks ask them.

    Returns
    -------
    tuple of str
        At least two for each chapter of :data:`CHAPTERS` (see :func:`chapter`).
    """
    return tuple(_EXERCISES)


def _exercise(name) -> _Exercise:
    if not isinstance(name, str):
        raise InputTypeError(f"name must be a str (one of {', '.join(names())}), got "
                             f"{type(name).__name__}")
    if name not in _EXERCISES:
        raise ValueError(f"name must be one of {', '.join(names())}, got {name!r}")
    return _EXERCISES[name]


def chapter(name: str) -> str:
    """The chapter of exercise ``name``: ``"02"``, ``"03"``, ``"04"`` or ``"06"``.

    Returns
    -------
    str
    """
    return _exercise(name).chapter


def prompt(name: str) -> str:
    """The task of exercise ``name``, as text citing the paper's equations.

    Returns
    -------
    str
        The notebooks show the same task with the equations typeset.
    """
    return _exercise(name).prompt


def given(name: str) -> dict:
    """What exercise ``name`` starts from: symbols, matrices (sympy or numpy), numbers.

    Returns
    -------
    dict
        A fresh dictionary on every call (changing it changes nothing else); numbers in
        ft, s and rad unless a key says otherwise (``max_input_deg``, ``limits_deg``).
    """
    return _exercise(name).given()


def solution(name: str):
    """The reference answer of exercise ``name``: the kind of object a student gives.

    Returns
    -------
    object
        A sympy expression or matrix, a numpy array, a tuple of them, a number or a
        function, as :func:`prompt` asks; :func:`check` passes it.


    Examples
    --------
    >>> solution("stationary_control").shape
    (2, 1)
    """
    ex = _exercise(name)
    return ex.reference(ex.given())


def mistakes(name: str) -> tuple[Mistake, ...]:
    """The typical wrong answers of exercise ``name`` that :func:`check` recognises.

    Returns
    -------
    tuple of Mistake
        Each with the hint :func:`check` gives for its answer.
    """
    ex = _exercise(name)
    g = ex.given()
    return tuple(Mistake(label, wrong(g), hint) for label, wrong, hint in ex.mistakes)


def check(name: str, answer) -> Result:
    """Compare ``answer`` with the reference answer of exercise ``name``.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    answer : object
        What the exercise asks for (see :func:`prompt`); ``None`` for "not answered yet".

    Returns
    -------
    Result
        ``passed`` and, on failure, the hint of the typical mistake the answer matches or
        the exercise's generic hint. A wrong answer of any kind, shape or value never
        raises.

    Raises
    ------
    ValueError
        If ``name`` is not an exercise (the message lists them).

    Examples
    --------
    >>> print(check("limits_radians", None))
    limits_radians: not passed (not answered yet)
    hint: Each input's half-width in degrees times pi/180, in the order of INPUT_NAMES.
    >>> print(check("limits_radians", [5, 5, 22, 10]))
    limits_radians: not passed (differs at index 2: 22 instead of 0.384)
    hint: Degrees instead of radians: multiply by pi/180 (numpy.deg2rad); the
          code works in rad.
    >>> check("limits_radians", [5, 5, 22, 10]).hint[:27]
    'Degrees instead of radians:'
    """
    ex = _exercise(name)
    if _blank(answer, ex.probes):
        return Result(name, False, NOT_ANSWERED, ex.hint)
    g = ex.given()
    try:
        problem = ex.compare(answer, ex.reference(g))
    except Exception as exc:  # an answer sympy or numpy cannot handle is a wrong answer
        problem = f"could not compare the answer ({type(exc).__name__})"
    if problem is None:
        return Result(name, True, "correct")
    for _label, wrong, hint in ex.mistakes:
        try:
            if ex.compare(answer, wrong(g)) is None:
                return Result(name, False, problem, hint)
        except Exception:  # an answer that cannot be compared is not this mistake
            continue
    return Result(name, False, problem, ex.hint)
