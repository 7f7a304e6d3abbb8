"""A quasi-nonlinear R-50: the truth model every controller is judged on.

The module holds one concept: the truth model.

The linear model of eq. (14) (:mod:`r50lib.model`) linearizes the rigid-body motion
about hover with a level attitude and zero heading. Flying a path at 10 ft/s with a
heading that may swing far from zero breaks those assumptions; this module keeps the
identified aerodynamics exactly as the linear model has them and makes the rest exact.
State (17) and input (4), ft, s, rad:

    x = [u, v, p, q, phi, theta, a, b, w, r, r_fb, c, d, psi, N, E, D]
    u = [delta_lat, delta_lon, delta_ped, delta_col]

the 14 states of :data:`r50lib.model.STATE_NAMES` in the same order plus the inertial
position N, E, D (D positive down; the altitude is A = -D). The equations are exactly:

- **aerodynamic and rotor terms**: the hover linear model's entries (eqs. 1-13, the
  appendix matrix with errata 5 and 6, parameters from ``data/r50_parameters.csv``)
  applied to the state, with ``u, v, w`` replaced by the air-relative velocity
  ``[u, v, w] - T [W_N, W_E, W_D]`` (the wind, NED ft/s, rotated into body axes by the
  matrix ``T`` of eq. 57 as printed). Written ``F_aero(x_air) + B u``.
- **gravity**, exact instead of linearized (the trim thrust balances g):

  .. math::

      \\dot u \\mathrel{+}= -g \\sin\\theta, \\quad
      \\dot v \\mathrel{+}= g \\sin\\phi \\cos\\theta, \\quad
      \\dot w \\mathrel{+}= g (\\cos\\phi \\cos\\theta - 1)

  (eqs. 1, 2, 5 have ``-g theta``, ``+g phi`` and nothing);
- **rigid-body terms** ``r v - q w``, ``p w - r u``, ``q u - p v`` added to
  ``u_dot, v_dot, w_dot``, with the ground velocity (the terms erratum 7 notes the
  appendix leaves out, here about every state, not only a trim);
- the **3-2-1 Euler-angle kinematics** (eqs. 3-4 and ``psi_dot = r`` of the linear
  model are their small-angle forms):

  .. math::

      \\dot\\phi = p + (q \\sin\\phi + r \\cos\\phi) \\tan\\theta, \\quad
      \\dot\\theta = q \\cos\\phi - r \\sin\\phi, \\quad
      \\dot\\psi = (q \\sin\\phi + r \\cos\\phi) / \\cos\\theta;

- the **position** ``[N, E, D]_dot = T' [u, v, w]`` with ``T`` of eq. (57), transposed
  (erratum 8) -- the exact form of eqs. (38)-(39), which integrate ``u, v, w`` as if the
  body axes stayed aligned with north, east and down.

No other terms: no rotor inflow, no thrust change with the collective other than
``Z_col``, no cross-coupling beyond the appendix's. At the hover trim (the origin:
level, zero velocity, zero inputs) the Jacobian's first 14 rows are exactly the
matrices of ``model.r50("hover")``; away from it the model has what the linear one
lacks: the climb ``-u sin(theta)`` of a pitched helicopter flying forward, the cross-track
drift of a heading error, gravity at large bank.

Only hover is offered. The paper's cruise column is a linearization about an unknown
cruise speed whose trim-velocity terms the appendix drops (erratum 7); a nonlinear
model built on it could not reproduce ``model.r50("cruise")`` at any trim. The paths of
``data/trajectories`` are flown at 10 ft/s, in the hover regime.

Every function accepts a leading batch axis on the state, input and wind (one row per
Monte-Carlo sample or per reference step), and a model made by :meth:`R50.scaled`
carries one on its coefficients.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ._validation import as_choice, as_finite_array
from .digits import number
from .frames import body_from_local, north_east_up, sines_cosines
from .limits import to_bounds
from .model import INPUT_NAMES, NINPUTS, STATE_NAMES, VELOCITY_INDEX, assemble, parameters

if TYPE_CHECKING:
    import control

__all__ = ["CONDITIONS", "POSITION_NAMES", "NL_STATE_NAMES", "NSTATES", "POSITION_INDEX", "TRIM_TOLERANCE",
           "Trim", "R50"]

#: Flight conditions offered (see the module docstring for cruise).
CONDITIONS = ("hover",)
#: The inertial position states, ft, D positive down.
POSITION_NAMES = ("N", "E", "D")
#: The 17 states of the quasi-nonlinear model.
NL_STATE_NAMES = STATE_NAMES + POSITION_NAMES
#: The number of states, 17.
NSTATES = len(NL_STATE_NAMES)
#: The rows of N, E, D in the 17-state (``x[POSITION_INDEX] * frames.UP`` is N, E, A).
POSITION_INDEX = slice(len(STATE_NAMES), NSTATES)
#: Largest trim residual accepted (ft/s^2, rad/s^2, rad/s).
TRIM_TOLERANCE = 1e-10

_IU, _IV, _IP, _IQ, _IPHI, _ITHETA, _IA, _IB, _IW, _IR, _, _IC, _ID, _IPSI = range(14)
#: Trim unknowns: attitude, flapping and stabilizer bar, and the four inputs.
_TRIM_STATES = [_IPHI, _ITHETA, _IA, _IB, _IC, _ID]
#: The derivatives that must vanish in trim (the others do once p = q = r = r_fb = 0).
_TRIM_ROWS = [_IU, _IV, _IP, _IQ, _IA, _IB, _IW, _IR, _IC, _ID]
_TRIM_MAX_ITERATIONS = 50
#: The rows :func:`_exact_terms` adds to the linear part.
_EXACT_ROWS = np.array([_IU, _IV, _IW, _IPHI, _ITHETA, _IPSI, 14, 15, 16])
#: A trim attitude beyond this (rad) is not straight flight of this model.
_TRIM_MAX_ANGLE = np.deg2rad(60.0)


def _exact_terms(velocity, rates, trig, g):
    """The exact gravity, rigid-body, Euler-angle and position terms (module docstring).

    Arithmetic only, so that it runs on Python floats (one flight) and on numpy arrays
    (a batch) alike. Returns the additions to ``u_dot, v_dot, w_dot`` and the values of
    ``phi_dot, theta_dot, psi_dot, N_dot, E_dot, D_dot``.
    """
    ub, vb, wb = velocity
    p, q, r = rates
    cf, sf, ct, st = trig[:4]
    turn = q * sf + r * cf
    north, east, up = north_east_up(velocity, trig)
    return (r * vb - q * wb - g * st,
            p * wb - r * ub + g * sf * ct,
            q * ub - p * vb + g * (cf * ct - 1.0),
            p + turn * st / ct,
            q * cf - r * sf,
            turn / ct,
            north, east, -up)


class Trim(NamedTuple):
    """Steady straight flight: ``f(x, u) = [0, ..., 0, V_N, V_E, V_D]``.

    Attributes
    ----------
    x : (..., 17) numpy.ndarray
        The trim state, at N = E = D = 0.
    u : (..., 4) numpy.ndarray
        The trim input, rad.
    residual : float
        Largest ``|f(x, u) - [0, V]|`` over every component and batch row.
    """

    x: np.ndarray
    u: np.ndarray
    residual: float


def _batch_shape(arr: np.ndarray) -> tuple[int, ...]:
    return arr.shape[:-1]


class R50:
    """The quasi-nonlinear R-50 of the module docstring.

    Parameters
    ----------
    condition : {"hover"}
        Column of ``data/r50_parameters.csv`` whose derivatives the aerodynamic terms use.
    path : path-like, optional
        Another parameter file, as for :func:`r50lib.model.parameters`.

    Attributes
    ----------
    condition : str
    parameters : pandas.DataFrame
        The nominal parameters with their basis (:func:`r50lib.model.parameters`).
    factors : dict of str to numpy.ndarray
        The scale factors of a model made by :meth:`scaled` (empty for the nominal one).
    batch_shape : tuple of int
        ``()`` for one model, ``(S,)`` for S scaled models.

    Examples
    --------
    >>> heli = R50()
    >>> x, u, residual = heli.trim([10.0, 0.0, 0.0])
    >>> bool(residual <= TRIM_TOLERANCE), round(float(np.rad2deg(x[5])), 2)
    (True, -1.29)
    """

    def __init__(self, condition: str = "hover", path=None):
        as_choice(condition, "condition", CONDITIONS)
        self.condition = condition
        self.parameters = parameters(condition, path)
        self.factors: dict[str, np.ndarray] = {}
        self._set_coefficients(self.parameters["value"].to_dict())

    def __repr__(self) -> str:
        """One line: the condition, the sizes, and for a scaled model the batch and the
        parameters scaled (with their factors' range when one parameter is).

        Examples
        --------
        >>> R50()
        R50(hover, 17 states, 4 inputs)
        >>> R50().scaled({"X_u": [0.9, 1.1]})
        R50(hover, 17 states, 4 inputs; 2 models, X_u x0.9 to 1.1)
        """
        text = f"R50({self.condition}, {NSTATES} states, {NINPUTS} inputs"
        if not self.factors:
            return text + ")"
        names = list(self.factors)
        if len(names) == 1:
            factor = self.factors[names[0]]
            scaled = f"{names[0]} x{number(factor.min())} to {number(factor.max())}"
        else:
            more = f" and {len(names) - 3} more" if len(names) > 3 else ""
            scaled = f"scaled {', '.join(names[:3])}{more}"
        return f"{text}; {self.batch_shape[0]} models, {scaled})"

    def _set_coefficients(self, values: Mapping) -> None:
        A, B = assemble(values)
        A = A.copy()
        # Gravity and the kinematic rows are exact (module docstring), not linear.
        A[..., _IU, _ITHETA] = 0.0
        A[..., _IV, _IPHI] = 0.0
        A[..., [_IPHI, _ITHETA, _IPSI], :] = 0.0
        self.batch_shape = A.shape[:-2]
        self._A, self._B = A, B
        self._A17 = np.zeros(self.batch_shape + (NSTATES, NSTATES))
        self._A17[..., :14, :14] = A
        self._B17 = np.zeros(self.batch_shape + (NSTATES, NINPUTS))
        self._B17[..., :14, :] = B
        self._A17T = np.swapaxes(self._A17, -1, -2)
        self._B17T = np.swapaxes(self._B17, -1, -2)
        # One flight: f = [A B E] [x_air; u; exact terms], E placing the exact terms.
        place = np.zeros((NSTATES, _EXACT_ROWS.size))
        place[_EXACT_ROWS, np.arange(_EXACT_ROWS.size)] = 1.0
        self._single = (np.concatenate([self._A17, self._B17, place], axis=-1)
                        if not self.batch_shape else None)
        # Sparse form of [A B] for scaled models (see _linear).
        AB = np.concatenate([A, B], axis=-1).reshape((-1, 14, 14 + NINPUTS))
        rows, self._cols = np.nonzero(np.any(AB != 0.0, axis=0))
        self._coef = AB[:, rows, self._cols].reshape(self.batch_shape + (rows.size,))
        self._scatter = np.zeros((rows.size, NSTATES))
        self._scatter[np.arange(rows.size), rows] = 1.0
        self._g = np.asarray(values["g"], dtype=float)
        # The same sparse form for the compiled kernels (r50lib._truth_kernel): one row of
        # coefficients and of g per model, C-ordered for every batch as for one model (a
        # kernel is compiled once per memory layout of its arguments).
        models = int(np.prod(self.batch_shape))
        self._sparse = (np.array(self._coef.reshape(models, rows.size), dtype=float, order="C"),
                        np.array(rows, dtype=np.int64), np.array(self._cols, dtype=np.int64),
                        np.array(np.broadcast_to(self._g, (models,)), dtype=float))

    def scaled(self, factors) -> R50:
        """S models whose parameters are the nominal ones times a factor each.

        Parameters
        ----------
        factors : mapping of str to array_like of shape (S,)
            Parameter name (an index of :attr:`parameters`) to S finite factors > 0.
            ``N_rfb`` (basis "derived") is not drawn: it follows ``N_ped`` (eq. 6).

        Returns
        -------
        R50
            A model with :attr:`batch_shape` ``(S,)``: :meth:`f` and :meth:`jacobian`
            take states of shape (S, 17) (row s flies with model s).
        """
        if self.batch_shape:
            raise ValueError("factors: this model is already scaled; scale the nominal R50()")
        if not isinstance(factors, Mapping) or not factors:
            raise ValueError("factors must be a non-empty mapping of parameter name to an "
                             "array of S factors")
        names = list(self.parameters.index)
        values = self.parameters["value"].to_dict()
        size = None
        drawn = {}
        for name, factor in factors.items():
            if name not in names or name == "N_rfb":
                raise ValueError(f"factors: unknown or derived parameter {name!r}; valid names "
                                 f"are those of data/r50_parameters.csv except N_rfb")
            arr = as_finite_array(factor, f"factors[{name!r}]", ndim=1)
            if size is None:
                size = arr.size
            if arr.size != size or size < 1:
                raise ValueError(f"factors[{name!r}] must have the same length S >= 1 as the "
                                 f"others ({size}), got {arr.size}")
            if np.any(arr <= 0):
                raise ValueError(f"factors[{name!r}] must be > 0")
            drawn[name] = arr
            values[name] = values[name] * arr
        values["N_rfb"] = -np.asarray(values["N_ped"])
        out = object.__new__(R50)
        out.condition = self.condition
        out.parameters = self.parameters
        out.factors = drawn
        out._set_coefficients(values)
        return out

    # ------------------------------------------------------------------ dynamics
    def f_unchecked(self, x, u, wind=None) -> np.ndarray:
        """The state derivative of :meth:`f` without its argument checks: the NumPy
        reference of the compiled kernels (:mod:`r50lib._truth_kernel`), and the inner loop
        of :func:`r50lib.sampled.rk4_step` on its reference path.

        One flight (``x`` of shape (17,) on an unscaled model) is evaluated with Python
        floats for the nonlinear terms, which is several times faster than numpy on
        scalars; a batch with numpy arrays. Both use :func:`_exact_terms`.

        Parameters
        ----------
        x : (..., 17) numpy.ndarray
            Float state, :data:`NL_STATE_NAMES` (ft, ft/s, rad, rad/s); not checked.
        u : (..., 4) numpy.ndarray
            Float inputs in rad; not checked.
        wind : (..., 3) numpy.ndarray, optional
            Float wind velocity N, E, D in ft/s; not checked.

        Returns
        -------
        (..., 17) numpy.ndarray
            As :meth:`f` for arguments it accepts; for others, whatever numpy makes of
            them (call :meth:`f` on anything not already checked).
        """
        if x.ndim == 1 and not self.batch_shape:
            ub, vb, p, q, phi, theta, _, _, wb, r = x[:10].tolist()
            psi = float(x[_IPSI])
            trig = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                    math.cos(psi), math.sin(psi))
            air = x
            if wind is not None:
                air = x.copy()
                air[list(VELOCITY_INDEX)] -= body_from_local(wind.tolist(), trig)
            terms = _exact_terms((ub, vb, wb), (p, q, r), trig, float(self._g))
            return self._single @ np.concatenate([air, u, terms])
        trig = sines_cosines(x[..., _IPHI], x[..., _ITHETA], x[..., _IPSI])
        air = x
        if wind is not None:
            air = x.copy()
            gust = np.stack(body_from_local(np.moveaxis(wind, -1, 0), trig), axis=-1)
            air[..., list(VELOCITY_INDEX)] -= gust
        out = self._linear(air, u)
        terms = np.stack(np.broadcast_arrays(*_exact_terms(
            (x[..., _IU], x[..., _IV], x[..., _IW]), (x[..., _IP], x[..., _IQ], x[..., _IR]),
            trig, self._g)), axis=-1)
        shape = np.broadcast_shapes(out.shape, terms.shape[:-1] + (NSTATES,))
        if out.shape != shape:
            out = np.broadcast_to(out, shape).copy()
        out[..., _EXACT_ROWS] += terms
        return out

    def _linear(self, x, u) -> np.ndarray:
        """``A x + B u`` of the aerodynamic and rotor terms, for a batch of rows.

        For a scaled model the products use the sparsity of the appendix matrix: the
        nonzero coefficients (S, nnz) times the gathered states, summed into their rows
        by one product with a 0/1 matrix (instead of S small matrix products).
        """
        if not self.batch_shape:
            return x @ self._A17T + u @ self._B17T
        shape = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        xu = np.concatenate([np.broadcast_to(x[..., :14], shape + (14,)),
                             np.broadcast_to(u, shape + (NINPUTS,))], axis=-1)
        return (self._coef * xu[..., self._cols]) @ self._scatter

    def _check(self, x, u, wind):
        x = as_finite_array(x, "x")
        u = as_finite_array(u, "u")
        if x.ndim < 1 or x.shape[-1] != NSTATES:
            raise ValueError(f"x must have shape (..., {NSTATES}) (states {', '.join(NL_STATE_NAMES)}), "
                             f"got {x.shape}")
        if u.ndim < 1 or u.shape[-1] != NINPUTS:
            raise ValueError(f"u must have shape (..., {NINPUTS}) (inputs in rad), got {u.shape}")
        shapes = [self.batch_shape, _batch_shape(x), _batch_shape(u)]
        if wind is not None:
            wind = as_finite_array(wind, "wind")
            if wind.ndim < 1 or wind.shape[-1] != 3:
                raise ValueError(f"wind must be None or have shape (..., 3) (N, E, D in ft/s), "
                                 f"got {wind.shape}")
            shapes.append(_batch_shape(wind))
        try:
            np.broadcast_shapes(*shapes)
        except ValueError:
            raise ValueError(f"x, u and wind must have broadcastable batch shapes (and match the "
                             f"model's {self.batch_shape}), got {shapes[1:]}") from None
        return x, u, wind

    def f(self, x, u, wind=None) -> np.ndarray:
        """The state derivative ``x_dot = f(x, u, wind)`` of the module docstring.

        Parameters
        ----------
        x : (..., 17) array_like
            State, :data:`NL_STATE_NAMES` (ft, ft/s, rad, rad/s).
        u : (..., 4) array_like
            Inputs in rad.
        wind : (..., 3) array_like, optional
            Wind velocity N, E, D in ft/s (air moving toward +N for W_N > 0).

        Returns
        -------
        (..., 17) numpy.ndarray
            The batch shape is the broadcast of those of ``x``, ``u``, ``wind`` and the
            model (:attr:`batch_shape`).
        """
        return self.f_unchecked(*self._check(x, u, wind))

    def jacobian(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """``(df/dx, df/du)`` at ``(x, u)`` without wind, analytic, batched like :meth:`f`.

        Returns
        -------
        A : (..., 17, 17) numpy.ndarray
        B : (..., 17, 4) numpy.ndarray
        """
        x, u, _ = self._check(x, u, None)
        cf, sf, ct, st, cp, sp = trig = sines_cosines(x[..., _IPHI], x[..., _ITHETA],
                                                      x[..., _IPSI])
        shape = np.broadcast_shapes(self.batch_shape, _batch_shape(x), _batch_shape(u))
        A = np.zeros(shape + (NSTATES, NSTATES))
        A[..., :14, :14] = self._A
        B = np.zeros(shape + (NSTATES, NINPUTS))
        B[..., :14, :] = self._B
        ub, vb, wb = x[..., _IU], x[..., _IV], x[..., _IW]
        p, q, r = x[..., _IP], x[..., _IQ], x[..., _IR]
        g = self._g
        # u_dot: -g sin(theta) + r v - q w
        A[..., _IU, _ITHETA] += -g * ct
        A[..., _IU, _IR] += vb
        A[..., _IU, _IV] += r
        A[..., _IU, _IQ] += -wb
        A[..., _IU, _IW] += -q
        # v_dot: g sin(phi) cos(theta) + p w - r u
        A[..., _IV, _IPHI] += g * cf * ct
        A[..., _IV, _ITHETA] += -g * sf * st
        A[..., _IV, _IP] += wb
        A[..., _IV, _IW] += p
        A[..., _IV, _IR] += -ub
        A[..., _IV, _IU] += -r
        # w_dot: g (cos(phi) cos(theta) - 1) + q u - p v
        A[..., _IW, _IPHI] += -g * sf * ct
        A[..., _IW, _ITHETA] += -g * cf * st
        A[..., _IW, _IQ] += ub
        A[..., _IW, _IU] += q
        A[..., _IW, _IP] += -vb
        A[..., _IW, _IV] += -p
        # Euler-angle kinematics.
        tt = st / ct
        turn, cross = q * sf + r * cf, q * cf - r * sf
        A[..., _IPHI, _IP] = 1.0
        A[..., _IPHI, _IQ] = sf * tt
        A[..., _IPHI, _IR] = cf * tt
        A[..., _IPHI, _IPHI] = cross * tt
        A[..., _IPHI, _ITHETA] = turn / ct ** 2
        A[..., _ITHETA, _IQ] = cf
        A[..., _ITHETA, _IR] = -sf
        A[..., _ITHETA, _IPHI] = -turn
        A[..., _IPSI, _IQ] = sf / ct
        A[..., _IPSI, _IR] = cf / ct
        A[..., _IPSI, _IPHI] = cross / ct
        A[..., _IPSI, _ITHETA] = turn * st / ct ** 2
        # Position: [N, E, D]_dot = T' [u, v, w]; columns of T' and its angle derivatives.
        ones, zeros = np.ones_like(ub), np.zeros_like(ub)
        for col, unit in ((_IU, (ones, zeros, zeros)), (_IV, (zeros, ones, zeros)),
                          (_IW, (zeros, zeros, ones))):
            n, e, up = north_east_up(unit, trig)
            A[..., 14, col], A[..., 15, col], A[..., 16, col] = n, e, -up
        h = sf * vb + cf * wb
        gl = cf * vb - sf * wb
        fwd = ct * ub + st * h
        down = ct * h - st * ub
        north, east = cp * fwd - sp * gl, sp * fwd + cp * gl
        A[..., 14, _IPHI] = cp * st * gl + sp * h
        A[..., 15, _IPHI] = sp * st * gl - cp * h
        A[..., 16, _IPHI] = ct * gl
        A[..., 14, _ITHETA] = cp * down
        A[..., 15, _ITHETA] = sp * down
        A[..., 16, _ITHETA] = -fwd
        A[..., 14, _IPSI] = -east
        A[..., 15, _IPSI] = north
        return A, B

    def linearize(self, x0=None, u0=None) -> control.StateSpace:
        """The linearization ``d(dx)/dt = A dx + B du`` about ``(x0, u0)`` (no wind).

        Parameters
        ----------
        x0 : (17,) array_like, optional
            Default: the hover trim at the origin (all zero).
        u0 : (4,) array_like, optional
            Default: zero.

        Returns
        -------
        control.StateSpace
            17 states :data:`NL_STATE_NAMES`, 4 inputs, outputs the states. At the
            hover trim its first 14 rows are ``model.r50("hover")`` with zero N, E, D
            columns.

        Examples
        --------
        >>> from r50lib.model import r50
        >>> sys = R50().linearize()
        >>> bool(np.array_equal(sys.A[:14, :14], r50("hover").A))
        True
        """
        if self.batch_shape:
            raise ValueError("linearize needs one model; this one is scaled (batch "
                             f"{self.batch_shape}): use jacobian()")
        x0 = np.zeros(NSTATES) if x0 is None else as_finite_array(x0, "x0", shape=(NSTATES,))
        u0 = np.zeros(NINPUTS) if u0 is None else as_finite_array(u0, "u0", shape=(NINPUTS,))
        A, B = self.jacobian(x0, u0)
        import control  # at first use: python-control takes seconds to import
        return control.ss(A, B, np.eye(NSTATES), np.zeros((NSTATES, NINPUTS)), states=list(NL_STATE_NAMES),
                          inputs=list(INPUT_NAMES), outputs=list(NL_STATE_NAMES),
                          name=f"R-50 quasi-nonlinear ({self.condition}), linearized")

    # ------------------------------------------------------------------ trim
    def _trim_state(self, z, velocity, psi, trig_psi):
        """State of the trim unknowns ``z`` (phi, theta, a, b, c, d, inputs) at heading psi."""
        phi, theta = z[..., 0], z[..., 1]
        cp, sp = trig_psi
        trig = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), cp, sp)
        body = body_from_local(np.moveaxis(velocity, -1, 0), trig)
        x = np.zeros(z.shape[:-1] + (NSTATES,))
        x[..., list(VELOCITY_INDEX)] = np.stack(body, axis=-1)
        x[..., _TRIM_STATES] = z[..., :6]
        x[..., _IPSI] = psi
        return x, trig, body

    def trim(self, velocity_ned, heading=0.0, *, limits=None) -> Trim:
        """Steady straight flight at a velocity: the state and input, by Newton's method.

        Straight flight at a constant heading has ``p = q = r = 0`` (the Euler-angle
        kinematics) and so ``r_fb = 0`` (eq. 7); the body velocity is ``T`` (eq. 57) times
        the velocity. The 10 unknowns ``phi, theta, a, b, c, d`` and the four inputs make
        the 10 remaining derivatives (u, v, p, q, a, b, w, r, c, d rows) vanish.

        Parameters
        ----------
        velocity_ned : (..., 3) array_like
            Ground velocity N, E, D in ft/s (D positive down: a climb has V_D < 0).
        heading : float or array_like, optional
            psi in rad (broadcast against the velocity's batch shape).
        limits : optional
            Input limits in degrees (:func:`r50lib.limits.to_bounds`); default eqs.
            (45)-(48). A trim beyond them cannot be flown and is refused.

        Returns
        -------
        Trim
            With the largest residual, at most :data:`TRIM_TOLERANCE`.

        Raises
        ------
        ValueError
            ``velocity_ned`` when no trim exists: Newton's method does not converge, the
            attitude leaves +/-60 deg, or an input is beyond its limit.
        """
        velocity = as_finite_array(velocity_ned, "velocity_ned")
        if velocity.ndim < 1 or velocity.shape[-1] != 3:
            raise ValueError(f"velocity_ned must have shape (..., 3) (N, E, D in ft/s), "
                             f"got {velocity.shape}")
        psi = as_finite_array(heading, "heading")
        lower, upper = to_bounds(limits)
        try:
            shape = np.broadcast_shapes(self.batch_shape, _batch_shape(velocity), psi.shape)
        except ValueError:
            raise ValueError(f"velocity_ned and heading must have broadcastable batch shapes, "
                             f"got {velocity.shape} and {psi.shape}") from None
        velocity = np.broadcast_to(velocity, shape + (3,))
        psi = np.broadcast_to(psi, shape)
        trig_psi = (np.cos(psi), np.sin(psi))
        z = np.zeros(shape + (10,))
        residual = np.inf
        for _ in range(_TRIM_MAX_ITERATIONS):
            x, trig, body = self._trim_state(z, velocity, psi, trig_psi)
            u = z[..., 6:]
            F = self.f_unchecked(x, u)[..., _TRIM_ROWS]
            residual = float(np.max(np.abs(F), initial=0.0))
            if not np.isfinite(residual) or residual <= 0.01 * TRIM_TOLERANCE:
                break
            A, B = self.jacobian(x, u)
            cf, sf, ct, st = trig[:4]
            xb, yb, zb = body
            # d(T V)/dphi = (0, z, -y); d(T V)/dtheta = (-h, sf x, cf x), h = st f + ct D.
            h = cf * zb + sf * yb
            dvel = np.stack([np.stack([np.zeros_like(xb), zb, -yb], axis=-1),
                             np.stack([-h, sf * xb, cf * xb], axis=-1)], axis=-1)
            J = np.concatenate([A[..., _TRIM_STATES], B], axis=-1)[..., _TRIM_ROWS, :]
            J[..., :2] += A[..., _TRIM_ROWS, :][..., list(VELOCITY_INDEX)] @ dvel
            try:
                z = z - np.linalg.solve(J, F[..., None])[..., 0]
            except np.linalg.LinAlgError:
                break
        x, _, _ = self._trim_state(z, velocity, psi, trig_psi)
        u = z[..., 6:].copy()
        xdot = self.f_unchecked(x, u)
        target = np.zeros_like(xdot)
        target[..., 14:] = velocity
        residual = float(np.max(np.abs(xdot - target), initial=0.0))
        speed = np.linalg.norm(velocity, axis=-1)
        if not residual <= TRIM_TOLERANCE or np.any(np.abs(z[..., :2]) > _TRIM_MAX_ANGLE):
            raise ValueError(f"velocity_ned: no trim for straight flight at speed up to "
                             f"{float(np.max(speed)):.4g} ft/s (Newton's method reached a residual "
                             f"of {residual:.3g}, tolerance {TRIM_TOLERANCE:g})")
        beyond = (u < lower) | (u > upper)
        if beyond.any():
            k = int(np.argmax(beyond.reshape(-1, NINPUTS).any(axis=0)))
            worst = float(np.rad2deg(np.max(np.abs(u[..., k]))))
            raise ValueError(f"velocity_ned: no trim within the input limits at speed up to "
                             f"{float(np.max(speed)):.4g} ft/s: {INPUT_NAMES[k]} needs "
                             f"{worst:.3g} deg, beyond [{np.rad2deg(lower[k]):g}, "
                             f"{np.rad2deg(upper[k]):g}] deg (eqs. 45-48)")
        return Trim(x=x, u=u, residual=residual)
