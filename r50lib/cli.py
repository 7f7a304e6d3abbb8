"""Command line: ``python -m r50lib reproduce``, ``sweep`` and ``robustness``.

This module only parses the arguments and calls the jobs of the library:

- ``reproduce [--out DIR] [--force] [--dt DT] [--methods M ...] [--workers N] [--no-progress]``:
  :func:`r50lib.reproduce.reproduce`, the paper's Cases 1-4 flown and written to DIR
  (``claims.csv`` with a verdict per claim of the paper, ``table2.csv`` with Table 2
  in every frame and on the truth model, ``cases.csv``, our analogs of Figs. 2-13 and a README);
- ``sweep --out FILE [--eta ...] [--q ...] [--r ...] ...``:
  :func:`r50lib.sweep_job.weight_sweep`, a grid of weights evaluated on one reference,
  the table written to FILE (resumable) and the Pareto figure beside it.
- ``robustness --out FILE [--samples N] [--sigma S] [--controller tracker|paper]
  [--gusts INTENSITY] ...``: :func:`r50lib.robustness_job.robustness_study`, the
  controller flown on N aircraft with drawn derivatives, the table written to FILE
  (resumable) and a figure beside it.

:func:`main` turns the errors a user can cause into one line on stderr and an exit
status: an invalid argument (ValueError, TypeError) exits with 2, a
file that cannot be read or written (OSError) or a worker process that died
(:class:`r50lib.WorkerLost`, saying how to resume) with 1, an interruption
(Ctrl-C) with 130, saying what was kept. Run by ``make``, the environment variable
``R50LIB_MAKE_COMMAND`` (e.g. ``make reproduce``) makes the messages spell options as
``make reproduce ARGS=--force``.
"""

from __future__ import annotations

import argparse
import os
import sys

from . import _output, _store, robustness_job, sweep_job
from . import reproduce as _reproduce
from .cases import MAX_DT, METHODS
from .disturbance import INTENSITIES
from .sweep import DEFAULT_CHUNK_SIZE
from .trajectories import PAPER_TRAJECTORIES

__all__ = ["main"]


#: What the command line says it is, in ``--help``.
_DESCRIPTION = ("Reproduce Budiyono & Wibowo's optimal tracking controller for the R-50 "
                "helicopter (Cases 1-4: verdicts on the paper's claims, Table 2, Figs. 2-13), "
                "or sweep its weights.")
_EPILOG = ("examples: python -m r50lib reproduce --out results;  "
           "python -m r50lib sweep --out sweeps/grid.parquet --workers 2.  "
           "Run 'python -m r50lib COMMAND --help' for a command's options.")


def _option(option: str) -> str:
    """``option`` as the user types it: ``make reproduce ARGS=--force`` when run by make."""
    command = os.environ.get("R50LIB_MAKE_COMMAND")
    return f"{command} ARGS={option}" if command else option


def _run_reproduce(args: argparse.Namespace) -> None:
    _reproduce.reproduce(args.out, force=args.force, dt=args.dt, progress=not args.no_progress,
                         methods=args.methods, force_option=_option("--force"),
                         workers=args.workers)


def _run_sweep(args: argparse.Namespace) -> None:
    sweep_job.weight_sweep(args.out, trajectory=args.trajectory, eta=args.eta, q=args.q,
                           r=args.r, dt=args.dt, bounds=args.bounds, workers=args.workers,
                           scheduler=args.scheduler, chunk_size=args.chunk_size,
                           figure=args.figure, progress=not args.no_progress)


def _run_robustness(args: argparse.Namespace) -> None:
    robustness_job.robustness_study(
        args.out, samples=args.samples, sigma=args.sigma, controller=args.controller,
        case=args.case, design_model=args.design_model, gusts=args.gusts,
        trajectory=args.trajectory, seed=args.seed, workers=args.workers,
        scheduler=args.scheduler, chunk_size=args.chunk_size, figure=args.figure,
        progress=not args.no_progress)


def _add_robustness(sub) -> None:
    rob = sub.add_parser("robustness", help="fly a controller on aircraft with drawn derivatives "
                                            "(Monte Carlo), write the table and a figure")
    rob.set_defaults(job=_run_robustness)
    rob.add_argument("--out", required=True,
                     help="table file, .csv or .parquet (rerun the same command to resume)")
    rob.add_argument("--samples", type=int, default=1000, help="aircraft drawn (default 1000)")
    rob.add_argument("--sigma", type=float, default=0.2,
                     help="spread of the log-normal factors, 0 <= sigma <= "
                          f"{robustness_job.robustness.MAX_SIGMA:g} (default 0.2: 20 %%)")
    rob.add_argument("--controller", choices=list(robustness_job.CONTROLLERS), default="tracker",
                     help="the flight-worthy tracker or the paper's law (default: tracker)")
    rob.add_argument("--case", type=int, default=None,
                     help="with --controller paper: the paper's case whose weights it flies "
                          "(default 3)")
    rob.add_argument("--design-model", choices=list(robustness_job.DESIGN_MODELS), default=None,
                     help="with --controller paper: the model its law is designed on (default "
                          "hover, the flight's; the paper designs on cruise)")
    rob.add_argument("--gusts", choices=list(INTENSITIES), default=None,
                     help="Dryden turbulence, one record per aircraft (default: calm air)")
    rob.add_argument("--trajectory", choices=list(PAPER_TRAJECTORIES), default="rectangle",
                     help="paper trajectory, flown in its feasible version (default rectangle)")
    rob.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    rob.add_argument("--workers", type=int, default=1,
                     help="worker processes, at most one per chunk and per core (default 1: "
                          "this process)")
    rob.add_argument("--scheduler", default=None,
                     help="dask.distributed scheduler address to run on instead")
    rob.add_argument("--chunk-size", type=int, default=robustness_job.robustness.DEFAULT_CHUNK_SIZE,
                     help="aircraft flown together per chunk (default "
                          f"{robustness_job.robustness.DEFAULT_CHUNK_SIZE})")
    rob.add_argument("--figure", default=None,
                     help="figure path (default: OUT with suffix .robustness.png)")
    rob.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m r50lib", description=_DESCRIPTION,
                                     epilog=_EPILOG)
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="fly the paper's Cases 1-4; say which of its claims "
                                           "hold; write the claims, Table 2, cases.csv and "
                                           "Figs. 2-13")
    rep.set_defaults(job=_run_reproduce)
    rep.add_argument("--out", default="results", help="output folder (default: results)")
    rep.add_argument("--force", action="store_true",
                     help="write into a non-empty output folder, replacing only the files an "
                          "earlier reproduce wrote there")
    rep.add_argument("--dt", type=float, default=0.01,
                     help=f"controller sample period in s, 0 < dt <= {MAX_DT:g} (default 0.01; "
                          f"above about 0.03 the sampled LQR loops diverge, which is reported)")
    rep.add_argument("--methods", nargs="+", choices=list(METHODS), default=None,
                     help="run only these methods where they apply, at least 'lqr' and "
                          "'optimal' (the paper's; default: all; 'mpc' is the slowest): "
                          + "; ".join(f"{k}: {m.label}" for k, m in METHODS.items()))
    rep.add_argument("--workers", type=int, default=None,
                     help="processes that fly and draw (default 2, or 1 on a one-core machine; "
                          "the results are the same for any number)")
    rep.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    swp = sub.add_parser("sweep", help="evaluate a grid of weights (eta, Q = q I, R = r I) "
                                       "and write the table and a Pareto figure")
    swp.set_defaults(job=_run_sweep)
    swp.add_argument("--out", required=True,
                     help="table file, .csv or .parquet (rerun the same command to resume)")
    swp.add_argument("--trajectory", default="rectangle",
                     help="rectangle, rectangle_circle or a reference CSV (default: rectangle)")
    for name, values in sweep_job.SWEEP_DEFAULTS.items():
        swp.add_argument(f"--{name}", nargs="+", type=float, default=list(values),
                         help=f"values of {name} (default: {' '.join(map(str, values))})")
    swp.add_argument("--dt", type=float, default=0.01,
                     help=f"controller sample period in s, 0 < dt <= {MAX_DT:g} (default 0.01)")
    swp.add_argument("--bounds", choices=["saturate"], default=None,
                     help="saturate: fly the saturated LQR, the LQR input clipped to eqs. "
                          "(45)-(48) (eq. 56 with p = Kx; default: unbounded)")
    swp.add_argument("--workers", type=int, default=1,
                     help="worker processes, at most one per chunk and per core (default 1: "
                          "this process)")
    swp.add_argument("--scheduler", default=None,
                     help="dask.distributed scheduler address to run on instead")
    swp.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE,
                     help=f"distinct loops per chunk (default {DEFAULT_CHUNK_SIZE})")
    swp.add_argument("--figure", default=None,
                     help="Pareto figure path (default: OUT with suffix .pareto.png)")
    swp.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    _add_robustness(sub)
    return parser


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def main(argv=None) -> int:
    """Entry point of ``python -m r50lib`` and of the ``r50lib`` script.

    Returns
    -------
    int
        0 on success, 2 for an invalid argument, 1 when a file cannot be read or
        written or a worker process died, 130 when interrupted (argparse itself exits with 2 for unknown
        options).
    """
    args = _parser().parse_args(argv)
    try:
        args.job(args)
    except (ValueError, TypeError) as err:
        print(f"error: {_one_line(err)}", file=sys.stderr)
        return 2
    except (OSError, _store.WorkerLost) as err:
        print(f"error: {_one_line(err)}", file=sys.stderr)
        return 1
    except _output.Interrupted as err:
        print(f"interrupted: {_one_line(err)}" + (f"; {err.then}" if err.then else ""),
              file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("interrupted: nothing was written" + (
            " (reproduce writes only once everything is computed)"
            if args.command == "reproduce" else ""), file=sys.stderr)
        return 130
    return 0
