"""Symbolic checks of the paper's derivation, eqs. (15)-(33), and of its misprints
(one concept: the derivation in sympy).

Chapter 02 of the notebook series walks through the Hamilton-Jacobi-Bellman (HJB)
derivation of the Riccati equations step by step; this module holds the sympy
building blocks the chapter calls. :func:`steps` returns every step of eqs. (19)-(33),
each derived from the one before, on a system whose size and matrices the reader
chooses (:class:`Steps`). Two kinds of objects are used:

* **general symbolic matrices** (:class:`sympy.MatrixSymbol` of symbolic size
  ``n x n``, ``n x m``), where sympy's matrix calculus can do the step: the
  Hamiltonian (eq. 19), its gradient (eq. 20) and the stationary control (eq. 21);
* a **small concrete system** (explicit matrices whose entries are symbols, e.g.
  ``n = 2, m = 1``), where a step needs entry-wise algebra that sympy cannot do on
  matrix symbols: the value function and its derivatives (eqs. 25-27,
  :func:`value_function`), the HJB equation (23) written out (:func:`hjb_equation`) and
  the Riccati ODE read off it (:func:`riccati_from_hjb`, eqs. 28-31), the
  symmetrization of eq. (29) and the algebraic Riccati equation (eq. 32) with its
  several solutions (:func:`double_integrator_are`, :func:`are_solution_properties`).

The paper's misprints (NOTES section 3, items 2-4) are reproduced in their printed
form so that the notebook can show why they are wrong:

* eq. (25) prints the ansatz with the terminal weight ``H`` instead of ``K(t)``
  (:func:`hjb_residual` with ``ansatz="printed"``);
* eq. (28) misplaces an ``x`` in the last term (:func:`printed_eq28_last_term`);
* eqs. (16) and (44) print a double integral (:func:`scalar_regulator_costs`);
* eqs. (23) and (28) print the HJB equation as ``J_t* = min_u H`` instead of
  ``-J_t* = min_u H`` (NOTES erratum 11): read literally they give ``dK/dt`` with the
  wrong sign, which eqs. (30)-(31) then silently correct (:func:`riccati_from_hjb` with
  ``as_printed=True``).

It also holds eq. (42) as printed (:func:`augment_as_printed`), whose error rows
select ``u, v, p`` instead of ``u, v, w`` (NOTES erratum 1), so that chapter 04 can show
that the correction matters.

sympy is not a dependency of the numerical package: it comes with the ``notebooks``
extra (``pip install 'r50lib[notebooks]'``), and importing this module without it
raises an ImportError that says so.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

try:
    import sympy as sp
except ImportError as exc:  # only the notebooks (and this module) need sympy
    raise ImportError("r50lib.derivation needs sympy, which comes with the notebooks extra: "
                      "pip install 'r50lib[notebooks]'") from exc

from ._validation import as_finite_float
from .tracking import augment

__all__ = [
    "MatrixSymbols",
    "ConcreteSystem",
    "matrix_symbols",
    "hamiltonian",
    "control_gradient",
    "stationary_control",
    "concrete_system",
    "riccati_rhs",
    "hjb_matrix_form",
    "value_function",
    "hjb_equation",
    "riccati_from_hjb",
    "hjb_residual",
    "symmetrization_gap",
    "riccati_symmetry_gap",
    "printed_eq28_last_term",
    "scalar_regulator_costs",
    "double_integrator_are",
    "are_solution_properties",
    "augment_as_printed",
    "Steps",
    "steps",
]

HALF = sp.Rational(1, 2)


@dataclass(frozen=True)
class MatrixSymbols:
    """General symbolic matrices of the regulator problem (eqs. 15-16).

    ``x`` (n x 1), ``u`` (m x 1), costate ``lam`` (n x 1, the paper's ``J_x*^T``),
    ``A`` (n x n), ``B`` (n x m), ``Q`` (n x n), ``R`` (m x m), ``K`` (n x n).
    """

    x: sp.MatrixSymbol
    u: sp.MatrixSymbol
    lam: sp.MatrixSymbol
    A: sp.MatrixSymbol
    B: sp.MatrixSymbol
    Q: sp.MatrixSymbol
    R: sp.MatrixSymbol
    K: sp.MatrixSymbol


def matrix_symbols(n=None, m=None) -> MatrixSymbols:
    """Matrix symbols of size ``n`` (states) and ``m`` (inputs).

    Parameters
    ----------
    n, m : int or None
        Concrete sizes, or None for the symbolic sizes ``n`` and ``m``.
    """
    n = sp.Symbol("n", integer=True, positive=True) if n is None else int(n)
    m = sp.Symbol("m", integer=True, positive=True) if m is None else int(m)
    return MatrixSymbols(
        x=sp.MatrixSymbol("x", n, 1), u=sp.MatrixSymbol("u", m, 1),
        lam=sp.MatrixSymbol("lambda", n, 1), A=sp.MatrixSymbol("A", n, n),
        B=sp.MatrixSymbol("B", n, m), Q=sp.MatrixSymbol("Q", n, n),
        R=sp.MatrixSymbol("R", m, m), K=sp.MatrixSymbol("K", n, n),
    )


def hamiltonian(s: MatrixSymbols):
    """Eq. (19): ``H = 1/2 x'Qx + 1/2 u'Ru + lambda' (A x + B u)``, with ``lambda = J_x*'``."""
    return HALF * s.x.T * s.Q * s.x + HALF * s.u.T * s.R * s.u + s.lam.T * (s.A * s.x + s.B * s.u)


def control_gradient(s: MatrixSymbols):
    """``dH/du`` of eq. (20) as a column, with ``R = R'`` imposed (eq. 18).

    sympy differentiates ``1/2 u'Ru`` to ``1/2 (R + R') u``; the symmetry of ``R`` turns
    this into ``R u``, so the gradient is ``R u + B' lambda`` (the transpose of the
    row vector ``u'R + J_x* B`` that eq. 20 intends).
    """
    return (hamiltonian(s).diff(s.u)).subs(s.R.T, s.R).doit()


def stationary_control(s: MatrixSymbols):
    """Eq. (21): ``u* = -R^-1 B' lambda``."""
    return -s.R.inv() * s.B.T * s.lam


@dataclass(frozen=True)
class ConcreteSystem:
    """A small regulator problem with explicit symbolic entries.

    ``A`` (n x n), ``B`` (n x m) with free entries; ``Q`` (n x n) and ``R`` (m x m)
    symmetric; ``K`` (n x n) symmetric with entries that are functions of ``t``;
    ``H`` a constant symmetric matrix (the terminal weight); ``x`` the state.
    """

    t: sp.Symbol
    x: sp.Matrix
    A: sp.Matrix
    B: sp.Matrix
    Q: sp.Matrix
    R: sp.Matrix
    K: sp.Matrix
    H: sp.Matrix


def _symmetric(name: str, n: int, factory=sp.Symbol) -> sp.Matrix:
    return sp.Matrix(n, n, lambda i, j: factory(f"{name}{min(i, j) + 1}{max(i, j) + 1}"))


def concrete_system(n: int = 2, m: int = 1) -> ConcreteSystem:
    """An ``n``-state, ``m``-input system whose matrices have symbolic entries.

    Parameters
    ----------
    n, m : int
        Sizes, ``1 <= n <= 4`` and ``1 <= m <= n`` (the expressions grow fast).
    """
    if not isinstance(n, int | np.integer) or not 1 <= n <= 4:
        raise ValueError(f"n must be an integer in [1, 4], got {n!r}")
    if not isinstance(m, int | np.integer) or not 1 <= m <= n:
        raise ValueError(f"m must be an integer in [1, n={n}], got {m!r}")
    t = sp.Symbol("t", real=True)
    x = sp.Matrix(n, 1, lambda i, _j: sp.Symbol(f"x{i + 1}", real=True))
    A = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"a{i + 1}{j + 1}", real=True))
    B = sp.Matrix(n, m, lambda i, j: sp.Symbol(f"b{i + 1}{j + 1}", real=True))
    Q = _symmetric("q", n)
    R = _symmetric("r", m)
    K = _symmetric("k", n, lambda name: sp.Function(name, real=True)(t))
    H = _symmetric("h", n)
    return ConcreteSystem(t=t, x=x, A=A, B=B, Q=Q, R=R, K=K, H=H)


def riccati_rhs(A, B, Q, R, K) -> sp.Matrix:
    """Right-hand side of eq. (31): ``-K_dot = Q + K A + A' K - K B R^-1 B' K``."""
    return Q + K * A + A.T * K - K * B * R.inv() * B.T * K


def hjb_matrix_form(s: MatrixSymbols, as_printed: bool = False) -> tuple[sp.Eq, sp.Eq]:
    """Eqs. (23) and (28) in matrix form, as a student writes them.

    Eq. (23), the HJB equation with the control of eq. (21):
    ``-J_t = J_x A x + 1/2 x'Qx - 1/2 J_x B R^-1 B' J_x'`` with ``J_x`` the 1 x n row of
    partial derivatives of the optimal cost-to-go. Eq. (28), the same after eqs. (26)-(27)
    (``J_x = x'K``, ``J_t = 1/2 x' dK/dt x``, K symmetric):
    ``-1/2 x' dK/dt x = x'KAx + 1/2 x'Qx - 1/2 x'K B R^-1 B' K x``. ``as_printed=True``
    drops the minus signs on the left, as the paper prints both (erratum 11).

    Returns
    -------
    (eq23, eq28) : sympy.Eq, sympy.Eq
        Unevaluated equations of 1 x 1 matrix expressions.
    """
    n = s.x.shape[0]
    J_x, J_t = sp.MatrixSymbol("J_x", 1, n), sp.MatrixSymbol("J_t", 1, 1)
    K_dot = sp.MatrixSymbol(r"\dot{K}", n, n)
    sign = 1 if as_printed else -1
    rhs23 = J_x * s.A * s.x + HALF * s.x.T * s.Q * s.x - HALF * J_x * s.B * s.R.inv() * s.B.T * J_x.T
    rhs28 = (s.x.T * s.K * s.A * s.x + HALF * s.x.T * s.Q * s.x
             - HALF * s.x.T * s.K * s.B * s.R.inv() * s.B.T * s.K * s.x)
    return (sp.Eq(sign * J_t, rhs23, evaluate=False),
            sp.Eq(sign * HALF * s.x.T * K_dot * s.x, rhs28, evaluate=False))


def value_function(sys: ConcreteSystem) -> tuple[sp.Expr, sp.Matrix, sp.Expr]:
    """The quadratic value function and its partial derivatives, eqs. (25)-(27).

    Returns
    -------
    J : sympy.Expr
        ``J* = 1/2 x' K(t) x``, eq. (25) corrected (erratum 2: printed with ``H``).
    J_x : sympy.Matrix
        ``J_x* = x' K(t)``, a 1 x n row, eq. (26) (K symmetric).
    J_t : sympy.Expr
        ``J_t* = 1/2 x' dK/dt x``, eq. (27).
    """
    x, t = sys.x, sys.t
    J = (HALF * x.T * sys.K * x)[0, 0]
    J_x = sp.Matrix([[sp.expand(sp.diff(J, xi)) for xi in x]])
    J_t = sp.expand(sp.diff(J, t))
    return sp.expand(J), J_x, J_t


def hjb_equation(sys: ConcreteSystem, as_printed: bool = False) -> sp.Eq:
    """Eq. (23) written out with the value function of eqs. (25)-(27).

    The HJB equation with the stationary control of eq. (21) substituted,

    .. math::

        -J_t^* = J_x^* A x + \\tfrac12 x^T Q x - \\tfrac12 J_x^* B R^{-1} B^T J_x^{*T},

    as one scalar equation in the states and the entries of ``K(t)`` and their
    derivatives. ``as_printed=True`` gives the paper's form, ``J_t^* = ...`` (the sign
    of the left side is erratum 11).

    Returns
    -------
    sympy.Eq
        Both sides expanded.
    """
    _, J_x, J_t = value_function(sys)
    x = sys.x
    rhs = (J_x * sys.A * x + HALF * x.T * sys.Q * x
           - HALF * J_x * sys.B * sys.R.inv() * sys.B.T * J_x.T)[0, 0]
    return sp.Eq(J_t if as_printed else -J_t, sp.expand(rhs))


def riccati_from_hjb(sys: ConcreteSystem, as_printed: bool = False) -> sp.Matrix:
    """``dK/dt`` that makes eq. (23) hold for every state: eqs. (28)-(31).

    Both sides of :func:`hjb_equation` are quadratic forms in ``x``; they are equal for
    every ``x`` when the coefficients of every ``x_i x_j`` are, which fixes each
    ``dk_ij/dt``. With the HJB equation's sign this is eq. (31),
    ``-dK/dt = Q + K A + A' K - K B R^-1 B' K`` (:func:`riccati_rhs`); read as printed
    (``as_printed=True``) it is the same with the opposite sign.

    Returns
    -------
    sympy.Matrix
        ``dK/dt``, symmetric, in terms of the entries of ``K(t)``.
    """
    return _rates_for_every_state(hjb_equation(sys, as_printed), sys)


def _rates_for_every_state(equation: sp.Eq, sys: ConcreteSystem) -> sp.Matrix:
    """The ``dK/dt`` that makes ``equation`` (quadratic in ``x``) hold for every ``x``."""
    n, t = sys.x.rows, sys.t
    rates = {sp.Derivative(sys.K[i, j], t): sp.Symbol(f"kdot{i + 1}{j + 1}")
             for i in range(n) for j in range(i, n)}
    gap = sp.expand((equation.lhs - equation.rhs).subs(rates))
    coefficients = sp.Poly(gap, *sys.x).coeffs()
    solved = sp.solve(coefficients, list(rates.values()), dict=True)[0]
    return sp.Matrix(n, n, lambda i, j: solved[rates[sp.Derivative(sys.K[min(i, j), max(i, j)],
                                                                    t)]])


def hjb_residual(sys: ConcreteSystem, ansatz: str = "corrected",
                 substitute_riccati: bool = True) -> sp.Expr:
    """The HJB equation (23) evaluated with a quadratic value function.

    Returns ``J_t* + min_u H(x, u, J_x*, t)``, which is zero for the optimal value
    function. ``min_u H`` uses the stationary control ``u* = -R^-1 B' J_x*'``
    (eq. 21).

    Parameters
    ----------
    sys : ConcreteSystem
        From :func:`concrete_system`.
    ansatz : {"corrected", "printed"}
        ``"corrected"``: ``J* = 1/2 x' K(t) x`` (erratum 2); ``"printed"``: eq. (25)
        as printed, ``J* = 1/2 x' H x`` with the constant terminal weight ``H``.
    substitute_riccati : bool
        With the corrected ansatz, replace ``K_dot`` by eq. (31). The result is then
        identically zero; without the substitution it is ``1/2 x' (K_dot + Q + KA + A'K
        - K B R^-1 B' K) x``, eq. (30).

    Returns
    -------
    sympy.Expr
        The expanded and simplified residual.
    """
    if ansatz not in ("corrected", "printed"):
        raise ValueError(f"ansatz must be 'corrected' or 'printed', got {ansatz!r}")
    x, t = sys.x, sys.t
    V = sys.K if ansatz == "corrected" else sys.H
    J = (HALF * x.T * V * x)[0, 0]
    J_t = sp.diff(J, t)
    J_x = sp.Matrix([[sp.diff(J, xi) for xi in x]])  # row vector, eq. (26)
    u = -sys.R.inv() * sys.B.T * J_x.T  # eq. (21)
    H = (HALF * x.T * sys.Q * x + HALF * u.T * sys.R * u + J_x * (sys.A * x + sys.B * u))[0, 0]
    residual = J_t + H
    if ansatz == "corrected" and substitute_riccati:
        K_dot = -riccati_rhs(sys.A, sys.B, sys.Q, sys.R, sys.K)
        residual = residual.subs({sp.Derivative(sys.K[i, j], t): K_dot[i, j]
                                  for i in range(x.rows) for j in range(i, x.rows)})
    return sp.simplify(sp.expand(residual))


def symmetrization_gap(sys: ConcreteSystem) -> sp.Expr:
    """Eq. (29): ``x'KAx - 1/2 x'(KA + A'K')x``, expanded (zero: a scalar is its transpose)."""
    x, K, A = sys.x, sys.K, sys.A
    lhs = (x.T * K * A * x)[0, 0]
    rhs = (HALF * x.T * (K * A + A.T * K.T) * x)[0, 0]
    return sp.expand(lhs - rhs)


def riccati_symmetry_gap(sys: ConcreteSystem) -> sp.Matrix:
    """``F - F'`` for the right-hand side ``F`` of eq. (31) with symmetric ``K``.

    Zero, so a symmetric ``K(t_f) = H`` stays symmetric for all t (the argument after
    eq. 30).
    """
    F = riccati_rhs(sys.A, sys.B, sys.Q, sys.R, sys.K)
    return sp.simplify(F - F.T)


def printed_eq28_last_term(n: int = 17, m: int = 4) -> str:
    """Try to form the last term of eq. (28) as printed, ``x'K B x R^-1 B' K' x``.

    With ``x`` n x 1 and ``B`` n x m, the product ``(K B) x`` is (n x m)(n x 1),
    undefined unless ``m = n``; and even then the 1 x 1 product ``x'KBx`` cannot
    multiply the m x m matrix ``R^-1``. The term exists only for ``n = m = 1``.
    Returns sympy's error message (the paper's sizes n = 17, m = 4 by default), or
    the expression's shape if it exists.
    """
    s = matrix_symbols(n, m)
    try:
        term = s.x.T * s.K * s.B * s.x * s.R.inv() * s.B.T * s.K.T * s.x
    except sp.ShapeError as exc:
        return f"ShapeError: {exc}"
    return f"defined, shape {term.shape}"


def scalar_regulator_costs(a, b, q, r, x0=1.0):
    """Single and double integrals of the optimal cost for ``x_dot = a x + b u``.

    Uses the stabilizing ARE root ``p`` (eq. 32 for n = m = 1), ``u = -(b p / r) x``
    and ``x(t) = x0 exp((a - b^2 p / r) t)``, all in exact sympy arithmetic with the
    horizon ``T`` symbolic.

    Returns
    -------
    dict
        ``p``: the ARE root; ``value``: ``1/2 p x0^2`` (eq. 25 at t = 0);
        ``single``: ``1/2 int_0^T (q x^2 + r u^2) dt`` and its limit ``single_inf``
        (T -> infinity); ``double``: ``1/2 int_0^T int_0^T (...) dt dt'`` as eqs. (16)
        and (44) print it, and its limit ``double_inf``. ``T`` is the horizon symbol.
    """
    a, b, q, r, x0 = (sp.nsimplify(v) for v in (a, b, q, r, x0))
    if not (q > 0 and r > 0 and b != 0):
        raise ValueError("need q > 0, r > 0 and b != 0")
    T, t, s = sp.symbols("T t s", positive=True)
    p = r * (a + sp.sqrt(a**2 + b**2 * q / r)) / b**2
    k = b * p / r
    x = x0 * sp.exp((a - b * k) * t)
    L = HALF * (q * x**2 + r * (k * x) ** 2)
    single = sp.simplify(sp.integrate(L, (t, 0, T)))
    double = sp.simplify(sp.integrate(L, (t, 0, T), (s, 0, T)))
    return {"T": T, "p": sp.simplify(p), "value": sp.simplify(HALF * p * x0**2),
            "single": single, "single_inf": sp.limit(single, T, sp.oo),
            "double": double, "double_inf": sp.limit(double, T, sp.oo)}


def double_integrator_are():
    """Every symmetric solution of the ARE (32) for the double integrator.

    ``x1' = x2, x2' = u``, ``Q = diag(q1, q2)``, ``R = r`` with positive symbols.

    Returns
    -------
    (symbols, solutions) : tuple
        ``symbols = (q1, q2, r)``; ``solutions``: list of 2 x 2 sympy matrices
        solving eq. (32) exactly. Only one of them is positive definite (the
        stabilizing solution a numerical solver returns).
    """
    q1, q2, r = sp.symbols("q1 q2 r", positive=True)
    p11, p12, p22 = sp.symbols("p11 p12 p22", real=True)
    A = sp.Matrix([[0, 1], [0, 0]])
    B = sp.Matrix([0, 1])
    P = sp.Matrix([[p11, p12], [p12, p22]])
    E = riccati_rhs(A, B, sp.diag(q1, q2), sp.Matrix([[r]]), P)
    sols = sp.solve([E[0, 0], E[0, 1], E[1, 1]], [p11, p12, p22], dict=True)
    return (q1, q2, r), [sp.simplify(P.subs(sol)) for sol in sols]


def are_solution_properties(A, B, R, P, values) -> dict:
    """What kind of ARE solution ``P`` is, at numerical ``values`` of its symbols.

    The ARE (32) picks n of the 2n eigenvalues of the Hamiltonian matrix
    ``[[A, -B R^-1 B'], [-Q, -A']]`` (which come in pairs ``+/- lambda``) as the poles of
    ``A - B R^-1 B' P``: the stabilizing solution takes the n stable ones, the others
    take at least one unstable one.

    Parameters
    ----------
    A, B, R : sympy.Matrix
        The system and input weight of eq. (32).
    P : sympy.Matrix
        A solution of eq. (32), e.g. one of :func:`double_integrator_are`.
    values : dict
        Numbers for the symbols of ``P`` (and of ``A, B, R``).

    Returns
    -------
    dict
        ``real`` (every entry real), ``P_eigenvalues``, ``closed_loop_poles`` (complex
        floats, sorted), ``definite`` (``"positive"``, ``"negative"``, ``"indefinite"``
        or ``"not real"``) and ``stabilizing`` (real, and every pole in the open left
        half-plane).
    """
    Pv = sp.Matrix(P).subs(values).evalf()
    real = all(sp.im(v) == 0 for v in Pv)
    closed = (sp.Matrix(A) - sp.Matrix(B) * sp.Matrix(R).inv() * sp.Matrix(B).T * Pv).subs(values)
    kind = float if real else complex      # a real matrix has exactly real or conjugate poles
    poles = np.linalg.eigvals(np.array(closed.evalf(), dtype=kind)).astype(complex)
    eig = np.linalg.eigvals(np.array(Pv, dtype=kind)).astype(complex)
    poles = poles[np.lexsort((poles.imag, poles.real))]
    eig = eig[np.lexsort((eig.imag, eig.real))]
    if not real:
        definite = "not real"
    elif np.all(eig.real > 0):
        definite = "positive"
    elif np.all(eig.real < 0):
        definite = "negative"
    else:
        definite = "indefinite"
    return {"real": real, "P_eigenvalues": eig, "closed_loop_poles": poles, "definite": definite,
            "stabilizing": bool(real and np.all(poles.real < 0))}


def augment_as_printed(plant, eta) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (42) exactly as printed: ``-eta I_3`` on the first three states u, v, p.

    The text (eqs. 38-39) derives ``e_dot = -eta [u, v, w]``; the printed matrix puts
    ``-eta I_3`` in columns 4-6 of ``A_aug``, i.e. on u, v and the roll rate p (NOTES
    erratum 1). :func:`r50lib.tracking.augment` is the corrected version; this
    function exists only to show that the correction matters.

    Returns
    -------
    (A_aug, B_aug) : numpy.ndarray, 17 x 17 and 17 x 4
    """
    eta = as_finite_float(eta, "eta", positive=True)
    A_aug, B_aug = augment(plant, eta)
    A_aug = A_aug.copy()
    A_aug[:3, 3:] = 0.0
    A_aug[range(3), range(3, 6)] = -eta
    return A_aug, B_aug


@dataclass(frozen=True)
class Steps:
    """The derivation of eqs. (19)-(33) on one concrete system, one field per step.

    Each step is computed from the one before it (:func:`steps`), as scalar or matrix
    sympy expressions in the entries of the system's matrices.

    Attributes
    ----------
    system : ConcreteSystem
        The system and weights (:func:`concrete_system`, possibly with given matrices).
    u, lam : sympy.Matrix
        The input (m x 1) and the costate ``lambda = J_x*'`` (n x 1), free symbols.
    J_x_free, J_t_free : sympy.Matrix, sympy.Symbol
        The row ``J_x*`` and ``J_t*`` as free symbols, before the ansatz.
    hamiltonian : sympy.Expr
        Eq. (19), ``H = 1/2 x'Qx + 1/2 u'Ru + lambda'(A x + B u)``.
    gradient : sympy.Matrix
        Eq. (20), ``dH/du`` as a column (``R u + B' lambda``).
    control : sympy.Matrix
        Eq. (21), ``u*``: the root of the gradient (``-R^-1 B' lambda``).
    hjb : sympy.Eq
        Eq. (23), ``-J_t* = H(x, u*, J_x*)``, the HJB equation with ``u*`` substituted and
        ``lambda = J_x*'`` (the sign as corrected, erratum 11).
    ansatz : sympy.Eq
        Eq. (25) corrected (erratum 2), ``J* = 1/2 x' K(t) x``.
    J_x, J_t : sympy.Matrix, sympy.Expr
        Eqs. (26)-(27): the partial derivatives of the ansatz, ``x'K`` and ``1/2 x' dK/dt x``.
    hjb_quadratic : sympy.Eq
        Eq. (28): eq. (23) with eqs. (26)-(27) substituted, a quadratic form in ``x`` on
        both sides.
    riccati_ode : sympy.Eq
        Eq. (31), ``dK/dt = -(Q + KA + A'K - K B R^-1 B' K)``: the rates that make eq. (28)
        hold for every ``x`` (eqs. 29-30 match the coefficients of every ``x_i x_j``).
    P : sympy.Matrix
        A constant symmetric matrix of symbols ``p_ij``, the steady state of ``K(t)``.
    are : sympy.Eq
        Eq. (32), ``0 = Q + PA + A'P - P B R^-1 B' P``: eq. (31) with ``dK/dt = 0``.
    gain : sympy.Matrix
        Eq. (33), the gain ``R^-1 B' P`` of ``u* = -gain x``: eq. (21) with
        ``lambda = P x``.
    """

    system: ConcreteSystem
    u: sp.Matrix
    lam: sp.Matrix
    J_x_free: sp.Matrix
    J_t_free: sp.Symbol
    hamiltonian: sp.Expr
    gradient: sp.Matrix
    control: sp.Matrix
    hjb: sp.Eq
    ansatz: sp.Eq
    J_x: sp.Matrix
    J_t: sp.Expr
    hjb_quadratic: sp.Eq
    riccati_ode: sp.Eq
    P: sp.Matrix
    are: sp.Eq
    gain: sp.Matrix

    def named(self) -> dict[str, object]:
        """The steps by the paper's equation number, in order (for display)."""
        return {"(19) Hamiltonian": self.hamiltonian, "(20) gradient dH/du": self.gradient,
                "(21) stationary control u*": self.control, "(23) HJB with u*": self.hjb,
                "(25) ansatz": self.ansatz, "(26) J_x*": self.J_x, "(27) J_t*": self.J_t,
                "(28) HJB with the ansatz": self.hjb_quadratic,
                "(31) Riccati ODE": self.riccati_ode, "(32) ARE": self.are, "(33) gain": self.gain}


def _given(value, default: sp.Matrix, name: str) -> sp.Matrix:
    if value is None:
        return default
    M = sp.Matrix(value)
    if M.shape != default.shape:
        raise ValueError(f"{name} must be {default.rows} x {default.cols}, got {M.rows} x {M.cols}")
    return M


def steps(n: int = 2, m: int = 1, *, A=None, B=None, Q=None, R=None) -> Steps:
    """The derivation of eqs. (19)-(33), step by step, on an ``n``-state, ``m``-input system.

    Each step is derived from the previous one: the gradient (20) differentiates the
    Hamiltonian (19); the control (21) solves ``gradient = 0``; eq. (23) substitutes it
    and ``lambda = J_x*'``; eqs. (26)-(27) differentiate the ansatz (25); eq. (28)
    substitutes them into eq. (23); eq. (31) reads ``dK/dt`` off eq. (28) for every
    ``x``; eq. (32) sets ``dK/dt = 0``; eq. (33) puts ``lambda = P x`` into eq. (21).

    Parameters
    ----------
    n, m : int
        Sizes, as for :func:`concrete_system` (``1 <= m <= n <= 4``).
    A, B, Q, R : array_like or sympy.Matrix, optional
        Matrices to use instead of the symbolic ones (numbers or sympy expressions), e.g.
        ``A=[[0, 1], [0, 0]], B=[[0], [1]]`` for the double integrator or
        ``Q=sympy.diag(q, q)`` for one weight. ``Q`` and ``R`` must be symmetric.

    Returns
    -------
    Steps
    """
    base = concrete_system(n, m)
    sys = replace(base, A=_given(A, base.A, "A"), B=_given(B, base.B, "B"),
                  Q=_given(Q, base.Q, "Q"), R=_given(R, base.R, "R"))
    for name in ("Q", "R"):
        M = getattr(sys, name)
        if sp.simplify(M - M.T) != sp.zeros(*M.shape):
            raise ValueError(f"{name} must be symmetric")
    x, t = sys.x, sys.t
    u = sp.Matrix(m, 1, lambda i, _j: sp.Symbol(f"u{i + 1}", real=True))
    lam = sp.Matrix(n, 1, lambda i, _j: sp.Symbol(f"lambda{i + 1}", real=True))
    H = sp.expand((HALF * x.T * sys.Q * x + HALF * u.T * sys.R * u + lam.T * (sys.A * x + sys.B * u))[0, 0])
    gradient = sp.Matrix([sp.diff(H, ui) for ui in u])
    solved = sp.solve(list(gradient), list(u), dict=True)[0]
    control = u.subs(solved).applyfunc(sp.simplify)
    J_x_free = sp.Matrix(1, n, lambda _i, j: sp.Symbol(f"J_x{j + 1}", real=True))
    J_t_free = sp.Symbol("J_t", real=True)
    costate = dict(zip(lam, J_x_free, strict=True))
    hjb = sp.Eq(-J_t_free, sp.expand(H.subs(dict(zip(u, control, strict=True))).subs(costate)))
    J = (HALF * x.T * sys.K * x)[0, 0]
    J_x = sp.Matrix([[sp.expand(sp.diff(J, xi)) for xi in x]])
    J_t = sp.expand(sp.diff(J, t))
    hjb_quadratic = sp.Eq(-J_t, sp.expand(hjb.rhs.subs(dict(zip(J_x_free, J_x, strict=True)))))
    K_dot = _rates_for_every_state(hjb_quadratic, sys)
    P = _symmetric("p", n)
    steady = {sys.K[i, j]: P[i, j] for i in range(n) for j in range(i, n)}
    are = sp.Eq(sp.zeros(n, n), (-K_dot).subs(steady).applyfunc(sp.expand), evaluate=False)
    u_steady = control.subs(dict(zip(lam, P * x, strict=True)))
    gain = (-u_steady.jacobian(x)).applyfunc(sp.simplify)
    return Steps(system=sys, u=u, lam=lam, J_x_free=J_x_free, J_t_free=J_t_free, hamiltonian=H,
                 gradient=gradient, control=control, hjb=hjb,
                 ansatz=sp.Eq(sp.Symbol("J^*"), sp.expand(J)), J_x=J_x, J_t=J_t,
                 hjb_quadratic=hjb_quadratic,
                 riccati_ode=sp.Eq(sys.K.diff(t), K_dot, evaluate=False), P=P, are=are, gain=gain)
