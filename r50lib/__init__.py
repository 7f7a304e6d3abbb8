r"""r50lib: a research companion for Budiyono & Wibowo, "Optimal Tracking Controller
Design for a Small Scale Helicopter".

The entry points a reader uses first are here: :func:`r50` (the model, eqs. 1-14 and
the appendix), :func:`design` (the LQR tracking design, eqs. 34-44), :func:`simulate`
(a flight of the sampled-data loop, Section 4), :func:`optimal` (the bounded optimum,
eqs. 45-56) and :mod:`sweep` (``sweep.run``: a grid of weights, Section 5). Every public
function refuses an argument of the wrong type with :class:`InputTypeError` (a
``TypeError``, and a ``ValueError`` for older callers) and a bad value with a
``ValueError``, both naming the argument::

    import r50lib
    from r50lib import trajectories
    d = r50lib.design(r50lib.r50("cruise"), eta=5, Q=1, R=1)
    sim = r50lib.simulate(d, trajectories.paper_trajectory("rectangle"))

Beyond the paper, the truth model and the controllers that fly it: :class:`R50` (the
quasi-nonlinear R-50), :func:`paper_law` (the paper's law on its 17 states),
:mod:`tracker` (``tracker.tracker``: the flight-worthy tracker) and :mod:`mpc_tracker`
(``mpc_tracker.mpc_tracker``: the receding-horizon tracker), flown by :func:`fly` and
read back from their files by :func:`load`::

    heli = r50lib.R50()
    ref = trajectories.feasible_trajectory("rectangle")
    flown = r50lib.fly(heli, r50lib.tracker.tracker(heli, ref), ref)
    law = r50lib.load(r50lib.paper_law(d, ref).export("law.json"))

Layers
------
Data flows one way. A module imports only from the layers above its own (the test
``tests/test_layers.py`` checks it; imports for type hints only do not count). A star
marks the layer beyond the paper (the truth model, the controllers that fly it, the
Monte Carlo); the others are the paper's or the infrastructure both share:

====  ==========================================  =======================================
 1    ``_numba``                                  numba: loaded at first use, how every
                                                  kernel is compiled, whether a kernel
                                                  module runs here
 2    ``_validation``, ``_paths``,                argument checks; where ``data/`` is;
      ``digits``, ``_qp_kernel``,                 how many digits a shown number keeps;
      ``_truth_kernel``, ``_lq_kernel``,          the QP solver's compiled block
      ``_engine_kernel``                          recursion (numba); the truth model's
                                                  compiled RK4 step and the tracker's
                                                  batched law (numba); the preview LQ
                                                  solution's compiled Riccati recursion
                                                  (numba); the sweep's compiled batch of
                                                  loops with its metrics (numba)
 3    ``model``, ``frames``, ``discretize``,      the R-50 model (eqs. 1-14, appendix),
      ``riccati``, ``qp``, ``_output``            eqs. 57-58, zero-order hold, eqs.
                                                  15-33, the box-constrained LQ solver,
                                                  what a job may write where
 4    ``trajectories``, ``limits``,               references; eqs. 45-48 (degrees in,
      ``disturbance``\*, ``_store``,              radians out); Dryden gusts (MIL-F-8785C);
      ``generic_qp``                              resumable chunk files; the bounded
                                                  problem for generic QP solvers
 5    ``tracking``, ``metrics``,                  eqs. 34-44 and Bryson's rule; every
      ``nonlinear``\*                             per-run rule and the run record; the
                                                  quasi-nonlinear R-50 (truth model)
 6    ``simulation``, ``derivation``,             the sampled loop; sympy checks of
      ``_engine``, ``tradeoff``,                  eqs. 15-33; the sweep's batched loops;
      ``controller``\*, ``sampled``\*,            the Pareto front of a table of runs;
      ``lq``\*, ``sensors``\*, ``margins``\*,     the controllers' interface and the
      ``waypoint``\*                              paper's law on the truth model; the
                                                  truth model sampled and linearized; the
                                                  LQ design both trackers share; the
                                                  sensors as data, their observability
                                                  and measurement; stability margins at
                                                  the plant input (LQR, sampled, LQG,
                                                  loop transfer recovery); the concluding
                                                  remarks' terminal condition, minimum
                                                  effort and terminal control
 7    ``bounded``, ``sweep``, ``tracker``\*,      eqs. 45-56; grids of weights; the
      ``flight``\*, ``first_example``,            flight-worthy tracker; flights on the
      ``exercises``, ``estimation``\*             truth model; the double integrator of
                                                  eqs. 34-44 in closed form (the book's
                                                  first example); exercises on eqs. 15-56
                                                  whose checks give hints; the Kalman
                                                  filter of the 17 states
 8    ``cases``, ``mpc_tracker``\*,               Section 4's four cases and methods; the
      ``pole_weights``\*, ``lqg``\*               receding-horizon tracker; the weights
                                                  and gains from target poles (Section
                                                  5's proposal), flown side by side; a
                                                  controller fed the filter's estimate
                                                  (LQG)
 9    ``plots``, ``claims``, ``robustness``\*,    every figure, by kind; Table 2 and the
      ``truth_cases``\*                           paper's claims, judged in every frame;
                                                  Monte Carlo over the model's
                                                  uncertainty; the cases on the truth model
10    ``reproduce``, ``sweep_job``,               the jobs: plan, fly, draw, write, report;
      ``robustness_job``\*, ``authority``\*       the smallest cyclic limit a weather takes
11    ``cli``                                     parse the command line, call a job
12    ``__main__``                                ``python -m r50lib``
====  ==========================================  =======================================

The package is flat, one module per concept, rather than split into a ``paper`` and a
``beyond`` sub-package: the two layers do not form a one-way chain of their own. The
paper's claims are judged on the truth model (``claims`` imports ``flight``, ``reproduce``
imports ``truth_cases``), the MPC tracker flies the paper's bounded problem
(``qp``), and both layers share ``metrics``, ``frames`` and ``trajectories``. A
sub-package boundary would be crossed both ways; the layers above are the direction
that holds, and the star shows where each module comes from.
"""

from . import mpc_tracker, sweep, tracker
from ._output import Interrupted
from ._store import WorkerLost
from ._validation import InputTypeError
from .bounded import optimal
from .controller import load, paper_law
from .flight import fly
from .model import r50
from .nonlinear import R50
from .simulation import simulate
from .tracking import design

__version__ = "0.1.0"

__all__ = ["r50", "design", "simulate", "optimal", "sweep", "R50", "fly", "paper_law", "tracker",
           "mpc_tracker", "load", "InputTypeError", "Interrupted", "WorkerLost"]
