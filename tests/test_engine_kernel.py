"""The compiled batch of the sweep (r50lib._engine_kernel) against the NumPy engine of r50lib._engine.

A sweep's table must agree with the reference path's to 1e-12 relative, unbounded and
saturated, stable, unstable and diverging designs alike (the divergence at the same
sample); ``compiled`` is checked before any work; without numba the sweep runs on the
reference path, saying so once, and ``import r50lib.sweep`` does not load the kernel.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from r50lib import _engine, _engine_kernel, sweep, tracking, trajectories
from r50lib.discretize import zoh
from r50lib.limits import to_bounds

pytestmark = pytest.mark.skipif(
    not _engine._KERNELS.usable(),
    reason=f"the compiled kernel is not available: {_engine._KERNELS.reason}")

#: A grid whose loops at dt = 0.02 s are stable, unstable (sampled-data) and diverging,
#: unbounded and saturated, over the whole rectangle (6,250 steps: 49 blocks of the engine).
GRID = {"eta": [0.01, 1.0, 10.0], "Q": [0.01, 0.1, 1.0, 10.0], "R": [0.01, 0.1, 1.0, 10.0]}
DT = 0.02


def _both(plant, reference, **kwargs):
    return [sweep.run(plant, reference, **GRID, dt=DT, progress=False, compiled=c, **kwargs)
            for c in (False, True)]


@pytest.mark.parametrize("bounds", [None, "saturate"])
def test_the_compiled_table_is_the_reference_table_to_1e_12(plant, bounds):
    reference = trajectories.paper_trajectory("rectangle")
    want, got = _both(plant, reference, bounds=bounds)
    assert (~want["stable"]).sum() >= 4 and want["stable"].sum() >= 4
    pd.testing.assert_series_equal(got["stable"], want["stable"])
    # a saturated loop whose linear sampled loop is unstable is chaotic (sweep.run): its
    # metrics and the time it diverges at depend on rounding, so only its verdict is
    # compared; every other row to 1e-12, its error (divergence time) exactly
    same = ~(want["error"].str.contains("sampled-data") & (bounds == "saturate"))
    assert same.sum() >= 24 and want.loc[same, "error"].str.contains("diverged").any()
    pd.testing.assert_frame_equal(got[same], want[same], rtol=1e-12, atol=0.0)


def test_a_batch_writes_what_the_reference_accumulates(plant, case3):
    # the raw accumulators of simulate_batch, for a design that saturates and one at rest
    reference = trajectories.from_waypoints([(60.0, 20.0, 5.0)], speed=15.0, dt=0.1, hold=1.0)
    Phi, Gamma = zoh(*tracking.position_augmented(plant), 0.01)
    ref = reference.resample(0.01)
    lower, upper = to_bounds()
    problem = _engine.Problem(A=np.asarray(plant.A), B=np.asarray(plant.B), Phi=Phi,
                              Gamma=Gamma, t0=float(ref.t[0]), dt=0.01, xyz=ref.xyz,
                              position=ref.position, velocity=ref.velocity, lower=lower,
                              upper=upper, saturate=False)
    K = np.stack([case3.K, np.zeros_like(case3.K)])
    Kz = K.copy()
    Kz[:, :, :3] *= -case3.eta
    G = case3.eta * K[:, :, :3]
    want, got = (_engine.simulate_batch(dataclasses.replace(problem, compiled=c), Kz, G)
                 for c in (False, True))
    assert want["n_saturated"][0] > 0 and np.isnan(want["diverged_at"]).all()
    for key in want:
        np.testing.assert_allclose(got[key], want[key], rtol=1e-12, atol=0.0, err_msg=key)
    assert got["energy"][1] == 0.0 and got["n_saturated"][1] == 0.0


def test_the_probe_passes_and_a_bad_compiled_is_refused_before_any_work(plant, short_ref,
                                                                         tmp_path):
    _engine_kernel.probe()
    out = tmp_path / "s.csv"
    for bad in ("yes", 1, 0.0):
        with pytest.raises(ValueError, match="compiled must be True, False or None"):
            sweep.run(plant, short_ref, 1.0, 1.0, 1.0, dt=0.1, progress=False, out=out,
                      compiled=bad)
    assert not any(tmp_path.iterdir())


def test_importing_the_sweep_loads_neither_numba_nor_the_kernel():
    code = ("import json, sys, r50lib.sweep; print(json.dumps(['r50lib._engine_kernel' in "
            "sys.modules, 'numba' in sys.modules]))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    env.pop("R50LIB_NO_NUMBA", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout
    assert json.loads(out) == [False, False]


_WITHOUT = textwrap.dedent("""
    import json, sys, warnings
    from r50lib import model, sweep, trajectories
    plant, ref = model.r50("cruise"), trajectories.paper_trajectory("rectangle")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = sweep.run(plant, ref, [0.01, 5.0], 1.0, [0.01, 1.0], dt=0.05, progress=False)
        second = sweep.run(plant, ref, [0.01, 5.0], 1.0, [0.01, 1.0], dt=0.05, progress=False,
                           compiled=False)
    notes = [str(w.message) for w in caught if "reference path" in str(w.message)]
    try:
        sweep.run(plant, ref, 1.0, 1.0, 1.0, dt=0.05, progress=False, compiled=True)
        refused = "no"
    except ValueError as exc:
        refused = str(exc)
    print(json.dumps({"same": bool(first.equals(second)), "notes": notes, "refused": refused,
                      "loaded": "r50lib._engine_kernel" in sys.modules}))
""")


@pytest.mark.slow
def test_without_numba_the_sweep_runs_on_the_reference_path_and_says_so_once():
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "R50LIB_NO_NUMBA": "1"}
    lines = subprocess.run([sys.executable, "-c", _WITHOUT], env=env, capture_output=True,
                           text=True, check=True).stdout.splitlines()
    result = json.loads(lines[-1])
    assert result["same"] and not result["loaded"]
    assert result["notes"] == ["r50lib's weight sweep runs on its slower NumPy reference path: "
                               "R50LIB_NO_NUMBA is set; install numba for the compiled batch "
                               "of loops"]
    assert result["refused"].startswith("compiled=True needs the compiled kernels")
