"""The book's first example: a double integrator with the paper's error augmentation.

A point mass on a line, position ``y`` (ft) and velocity ``v`` (ft/s), driven by a force
per unit mass ``u`` (ft/s^2): ``y_dot = v``, ``v_dot = u``. It is the R-50 of eqs.
(34)-(44) in miniature. The paper's model has velocities but no positions (its states
are u, v, w, not x, y, z); the augmentation adds the error ``e = eta (r - y)`` with, for a
constant reference, ``e_dot = -eta v`` (eqs. 37-39 for one axis). So the augmented state
is ``x_aug = [e; v]`` (:func:`system`): adding the position as well, ``[e; y; v]``, adds a
mode that no input moves (``e + eta y = eta r`` is constant), and the ARE then has no
stabilizing solution, the same failure as the misprinted eq. (42).

With ``Q = q I_2`` and ``R = r`` the ARE (32) has a closed form (:func:`closed_form`):

.. math::

    P = \\begin{bmatrix} \\sqrt{q/r}\\,p_{22}/\\eta & -\\sqrt{q r} \\\\
        -\\sqrt{q r} & p_{22} \\end{bmatrix}, \\quad
    p_{22} = \\sqrt{r\\,(q + 2\\eta\\sqrt{q r})},

the gain of eq. (33) is ``K = [-sqrt(q/r), sqrt(q/r + 2 eta sqrt(q/r))]`` and the
closed loop is a second-order system with ``omega_n^2 = eta sqrt(q/r)`` and damping
``zeta = 1/2 sqrt(2 + sqrt(q/r) / eta)``, never below ``1/sqrt(2)``.

:func:`response` flies the loop on a reference (a step or a ramp) with the gain that
:func:`r50lib.riccati.care` computes, the solver of the R-50 design. sympy comes with the
``notebooks`` extra, as for :mod:`r50lib.derivation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

try:
    import sympy as sp
except ImportError as exc:  # only the notebooks (and the symbolic modules) need sympy
    raise ImportError("r50lib.first_example needs sympy, which comes with the notebooks extra: "
                      "pip install 'r50lib[notebooks]'") from exc
from scipy import signal

from . import riccati
from ._validation import as_finite_array, as_finite_float
from .derivation import riccati_rhs

__all__ = ["STATE_NAMES", "FirstExample", "Response", "system", "closed_form", "response"]

#: The augmented state: the error ``e = eta (r - y)`` (ft) and the velocity ``v`` (ft/s).
STATE_NAMES = ("e", "v")


def system(eta, with_position: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``A_aug, B_aug`` of the augmented double integrator, eqs. (41)-(42) for one axis.

    Parameters
    ----------
    eta : float
        The error weight of eq. (37), dimensionless (``e = eta (r - y)`` in ft), > 0.
    with_position : bool
        False: ``x_aug = [e; v]``. True: ``x_aug = [e; y; v]``, which keeps the position
        the error already holds, an uncontrollable mode at 0.

    Returns
    -------
    (A_aug, B_aug) : numpy.ndarray, (n, n) and (n, 1)
    """
    eta = as_finite_float(eta, "eta", positive=True)
    if with_position:
        return (np.array([[0.0, 0.0, -eta], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]),
                np.array([[0.0], [0.0], [1.0]]))
    return np.array([[0.0, -eta], [0.0, 0.0]]), np.array([[0.0], [1.0]])


@dataclass(frozen=True)
class FirstExample:
    """The closed form of the first example, in the positive symbols ``eta, q, r``.

    ``A, B``: eqs. (41)-(42) for ``x_aug = [e; v]``; ``solutions``: every symmetric
    solution of the ARE (32); ``P``: the positive-definite one; ``K``: the gain of eq.
    (33), ``u = -K x_aug``; ``char_poly``: ``det(s I - A + B K)`` in the symbol ``s``;
    ``poles``: its two roots; ``omega_n``, ``zeta``: natural frequency (rad/s) and
    damping of the closed loop; ``ramp_lag``: the steady position error ``r - y`` (ft)
    on a ramp reference of unit speed (1 ft/s); ``rho``: the symbol of ``sqrt(q/r)``
    (:meth:`in_rho`).
    """

    eta: sp.Symbol
    q: sp.Symbol
    r: sp.Symbol
    rho: sp.Symbol
    s: sp.Symbol
    A: sp.Matrix
    B: sp.Matrix
    solutions: tuple
    P: sp.Matrix
    K: sp.Matrix
    char_poly: sp.Expr
    poles: tuple
    omega_n: sp.Expr
    zeta: sp.Expr
    ramp_lag: sp.Expr

    def in_rho(self, expr):
        """``expr`` with ``q = rho^2 r`` substituted and simplified: the gain, the poles and
        the ramp lag depend on ``eta`` and ``rho = sqrt(q/r)`` only, ``P`` on ``r`` too."""
        def one(e):
            return sp.simplify(sp.sympify(e).subs(self.q, self.rho**2 * self.r))
        return expr.applyfunc(one) if isinstance(expr, sp.MatrixBase) else one(expr)

    def at(self, eta, q, r) -> dict:
        """The closed form at numbers: ``P``, ``K`` (arrays) and ``poles`` (complex, sorted).

        Parameters
        ----------
        eta, q, r : float
            > 0.
        """
        values = {self.eta: as_finite_float(eta, "eta", positive=True),
                  self.q: as_finite_float(q, "q", positive=True),
                  self.r: as_finite_float(r, "r", positive=True)}
        poles = np.array([complex(p.subs(values)) for p in self.poles])
        return {"P": np.array(self.P.subs(values), dtype=float),
                "K": np.array(self.K.subs(values), dtype=float),
                "poles": np.sort_complex(poles)}


def _positive_definite(P: sp.Matrix) -> bool:
    """Sylvester's test, decided by sympy for every positive value of the symbols."""
    return bool(P[0, 0].is_positive and sp.simplify(P.det()).is_positive)


def closed_form() -> FirstExample:
    """Solve the ARE (32) of the first example with sympy and pick its stabilizing root.

    ``sympy.solve`` on the three entries of ``Q + P A + A' P - P B R^-1 B' P = 0``
    (``Q = q I_2``, ``R = r``) gives four symmetric solutions. The optimal cost-to-go
    ``J* = 1/2 x' P x`` (eq. 25) is positive for every ``x != 0`` (``Q > 0``), so ``P``
    must be positive definite; exactly one solution is, for all positive ``eta, q, r``
    (Sylvester's test, proved by sympy, not sampled), and it is the stabilizing one.

    Returns
    -------
    FirstExample

    Raises
    ------
    RuntimeError
        If sympy does not find exactly one positive-definite solution.
    """
    eta, q, r = sp.symbols("eta q r", positive=True)
    s = sp.Symbol("s")
    p11, p12, p22 = sp.symbols("p11 p12 p22", real=True)
    A = sp.Matrix([[0, -eta], [0, 0]])
    B = sp.Matrix([0, 1])
    P = sp.Matrix([[p11, p12], [p12, p22]])
    E = riccati_rhs(A, B, q * sp.eye(2), sp.Matrix([[r]]), P)
    found = sp.solve([E[0, 0], E[0, 1], E[1, 1]], [p11, p12, p22], dict=True)
    solutions = tuple(P.subs(sol).applyfunc(sp.simplify) for sol in found)
    definite = [S for S in solutions if _positive_definite(S)]
    if len(definite) != 1:
        raise RuntimeError(f"expected one positive-definite ARE solution, found {len(definite)}")
    P_pd = definite[0]
    K = (B.T * P_pd / r).applyfunc(sp.simplify)
    char_poly = sp.expand((s * sp.eye(2) - A + B * K).det())
    poles = tuple(sp.simplify(p) for p in sp.solve(char_poly, s))
    c0 = char_poly.coeff(s, 0)
    c1 = char_poly.coeff(s, 1)
    omega_n = sp.sqrt(c0)
    zeta = sp.simplify(c1 / (2 * omega_n))
    # A ramp of unit speed: steady state v = 1, v_dot = 0, so 0 = u = -K [eta (r - y); 1].
    lag = sp.Symbol("lag")
    ramp_lag = sp.solve((K * sp.Matrix([eta * lag, 1]))[0, 0], lag)[0]
    return FirstExample(eta=eta, q=q, r=r, rho=sp.Symbol("rho", positive=True), s=s, A=A, B=B,
                        solutions=solutions, P=P_pd, K=K,
                        char_poly=char_poly, poles=poles, omega_n=sp.simplify(omega_n), zeta=zeta,
                        ramp_lag=sp.simplify(ramp_lag))


@dataclass(frozen=True)
class Response:
    """A flight of the first example: time ``t`` (s), reference ``reference`` and
    position ``y`` (ft), velocity ``v`` (ft/s), input ``u`` (ft/s^2) and the tracking
    error ``reference - y`` (ft), all on ``t``."""

    t: np.ndarray
    reference: np.ndarray
    y: np.ndarray
    v: np.ndarray
    u: np.ndarray
    error: np.ndarray


def response(eta, q, r, t, reference) -> Response:
    """The closed loop ``u = -K [eta (r(t) - y); v]`` flown on a reference, from rest at 0.

    ``K`` is the gain of :func:`r50lib.riccati.care` on :func:`system` with ``Q = q I``,
    ``R = r`` (the R-50's solver). The error is fed as ``eta (r(t) - y)``, as for the
    R-50 on a moving reference point (eqs. 38-39). The loop is linear and time-invariant,
    so :func:`scipy.signal.lsim` integrates it exactly for a reference that is linear
    between the samples (a step from t = 0, a ramp): no step size to choose.

    Parameters
    ----------
    eta, q, r : float
        Weights, > 0.
    t : (k,) array_like
        Increasing times (s), starting at 0.
    reference : (k,) array_like
        ``r(t)`` (ft) on ``t``.

    Returns
    -------
    Response
    """
    eta = as_finite_float(eta, "eta", positive=True)
    q = as_finite_float(q, "q", positive=True)
    r = as_finite_float(r, "r", positive=True)
    t = as_finite_array(t, "t", ndim=1)
    reference = as_finite_array(reference, "reference", shape=t.shape)
    if t.size < 2 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise ValueError("t must increase from 0 with at least two samples")
    A, B = system(eta)
    k_e, k_v = (B.T @ riccati.care(A, B, q * np.eye(2), r) / r).ravel()
    # In [y, v]: v_dot = u = -k_e eta (r - y) - k_v v.
    loop = signal.StateSpace([[0.0, 1.0], [k_e * eta, -k_v]], [[0.0], [-k_e * eta]],
                             np.eye(2), np.zeros((2, 1)))
    _, _, states = signal.lsim(loop, reference, t, X0=np.zeros(2))
    y, v = states[:, 0], states[:, 1]
    u = -k_e * eta * (reference - y) - k_v * v
    return Response(t=t, reference=reference, y=y, v=v, u=u, error=reference - y)
