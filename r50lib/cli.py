"""Command line: ``python -m r50lib reproduce [--out DIR] [--force] [--dt DT]``.

``reproduce`` flies the paper's Cases 1-4 (Section 4) and writes to DIR:

- ``table2.csv``: the paper's Table 2 and ours, one row per case, source and frame
  (ours in the local frame of eq. 58, as the paper, and in the body-integrated frame);
- ``cases.csv``: one row per case and method (:data:`r50lib.cases.ROW_COLUMNS`),
  the paper's method first;
- ``figures/fig02.png`` ... ``figures/fig13.png``: our analogs of Figs. 2-13.

It prints the Table 2 comparison and one verdict line per case. Everything is
checked, then computed, and only then written, so a failure leaves DIR untouched.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd
from tqdm.auto import tqdm

from . import plots
from ._validation import as_finite_float
from .cases import case_methods, case_rows, load_cases, paper_table2, run_case, table2, verdict

__all__ = ["main", "reproduce"]

#: Largest accepted controller sample period in s (the trajectory files are sampled
#: every 0.1 s; a coarser controller would skip their corners).
MAX_DT = 0.1


def _validate(out, force: bool, dt) -> tuple[Path, float]:
    """Check the arguments of :func:`reproduce`; return ``(out, dt)``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ValueError(f"--out: folder {str(out)!r} is not empty; use --force to write into "
                         f"it (files of the same name are replaced)")
    dt = as_finite_float(dt, "dt", positive=True)
    if dt > MAX_DT:
        raise ValueError(f"dt must be in (0, {MAX_DT:g}] s, got {dt:g}")
    return out, dt


def reproduce(out="results", *, force: bool = False, dt=0.01, progress: bool = True,
              stream=None) -> pd.DataFrame:
    """Run Cases 1-4 and write ``table2.csv``, ``cases.csv`` and ``figures/`` to ``out``.

    Parameters
    ----------
    out : str or path-like, optional
        Output folder (default ``results``); created if needed. Must be empty unless
        ``force``.
    force : bool, optional
        Write into a non-empty folder, replacing files of the same name.
    dt : float, optional
        Controller sample period in s, ``0 < dt <= 0.1`` (default 0.01, 100 Hz).
        Larger steps are only for quick checks.
    progress : bool, optional
        Show progress bars (on stderr).
    stream : file-like, optional
        Where the comparison and verdicts are printed; default stdout.

    Returns
    -------
    pandas.DataFrame
        The ``cases.csv`` table.

    Raises
    ------
    ValueError
        Before any work, for a non-empty ``out`` without ``force`` or ``dt`` out of
        range.
    """
    out, dt = _validate(out, force, dt)
    stream = sys.stdout if stream is None else stream
    cases = load_cases()
    paper = paper_table2()

    total = sum(len(case_methods(c)) for c in cases.values())
    runs = {}
    with tqdm(total=total, desc="flying cases", unit="run", disable=not progress,
              file=sys.stderr) as bar:
        for number, case in cases.items():
            runs[number] = {}
            for key in case_methods(case):
                bar.set_postfix_str(f"case {number}: {key}")
                runs[number].update(run_case(case, dt, methods=(key,)))
                bar.update()
    rows = pd.concat([case_rows(cases[n], r) for n, r in runs.items()], ignore_index=True)
    t2 = table2(runs, paper)
    lines = [verdict(cases[n], r, paper) for n, r in runs.items()]

    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    t2.to_csv(out / "table2.csv", index=False)
    rows.to_csv(out / "cases.csv", index=False)
    kinds = (plots.trajectory, plots.velocity, plots.controls)
    with tqdm(total=3 * len(cases), desc="drawing figures", unit="fig", disable=not progress,
              file=sys.stderr) as bar:
        for number, case in cases.items():
            sim = next(iter(runs[number].values()))
            label = rows.loc[rows["case"] == number, "method"].iloc[0]
            for kind, fig_no, caption in zip(kinds, case.figures, case.captions, strict=True):
                title = f"Fig. {fig_no} (r50lib): {caption}, {case.weights}\n{label}"
                kind(sim, title=title).savefig(figures / f"fig{fig_no:02d}.png", dpi=110)
                bar.update()

    print("Table 2: tracking error (MSE; velocities (ft/s)^2, positions ft^2)", file=stream)
    with pd.option_context("display.width", 200, "display.max_colwidth", 40):
        print(t2.to_string(index=False, float_format=lambda v: f"{v:.4g}"), file=stream)
    print(file=stream)
    for line in lines:
        print(line, file=stream)
    print(f"\nwrote {out / 'table2.csv'}, {out / 'cases.csv'} and {3 * len(cases)} figures "
          f"in {figures}", file=stream)
    return rows


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m r50lib", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="fly the paper's Cases 1-4 and write Table 2, "
                                           "cases.csv and Figs. 2-13")
    rep.add_argument("--out", default="results", help="output folder (default: results)")
    rep.add_argument("--force", action="store_true",
                     help="write into a non-empty output folder")
    rep.add_argument("--dt", type=float, default=0.01,
                     help=f"controller sample period in s, 0 < dt <= {MAX_DT:g} "
                          f"(default 0.01; larger only for quick checks)")
    rep.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    return parser


def main(argv=None) -> int:
    """Entry point of ``python -m r50lib`` and of the ``r50lib`` script.

    Returns
    -------
    int
        0 on success, 2 for invalid arguments.
    """
    args = _parser().parse_args(argv)
    try:
        _validate(args.out, args.force, args.dt)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    reproduce(args.out, force=args.force, dt=args.dt, progress=not args.no_progress)
    return 0
