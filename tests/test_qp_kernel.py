"""The compiled block recursion (r50lib._qp_kernel) against the NumPy reference of r50lib.qp.

The two implementations of a Newton step must agree to 1e-12 relative on random
time-invariant and time-varying problems (every branch: terminal cost or none, a
singular cost-to-go, blocks of one stage, a shorter last block); whole solves must take
the same iterations to the same answer; and without numba the package must still solve,
on the reference path, saying so once.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from test_qp import random_ltv_problem, random_problem

from r50lib import _numba, _qp_kernel, qp

pytestmark = pytest.mark.skipif(not qp._KERNELS.usable(),
                                reason=f"the compiled kernels are not available: {qp._KERNELS.reason}")


def _relative(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _step(problem, block, sigma, rhs, compiled):
    cond = qp.Condenser.for_problem(problem, block)
    HN = None if problem.terminal is None else problem.terminal[0]
    return cond.factor(sigma, HN, compiled=compiled).solve(*rhs)


def _draws(problem, seed):
    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    rng = np.random.default_rng(seed)
    sigma = rng.uniform(0, 5, size=(N, m))
    return sigma, (rng.normal(size=(N, n)), rng.normal(size=(N, m)), rng.normal(size=(N, n)))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("block, rtol", [(1, 1e-12), (3, 1e-12), (qp.BLOCK_VARYING, 1e-12),
                                         (qp.BLOCK_INVARIANT, 1e-12), (37, 1e-10)])
@pytest.mark.parametrize("kind", ["lti", "lti terminal", "lti zero Hz", "ltv", "ltv no terminal"])
def test_newton_step_agrees_with_the_reference(kind, block, rtol, seed):
    # The default block lengths and shorter ones agree to 1e-12 (measured: at most 2.2e-13
    # over six seeds); longer blocks of these slightly unstable plants are worse
    # conditioned and both implementations' rounding grows with it (measured: 1e-11 at 37).
    N = 97                                          # every block length but 1 leaves a shorter last one
    if kind.startswith("lti"):
        problem = random_problem(seed, n=6, m=3, N=N, terminal="terminal" in kind)
        if "zero Hz" in kind:                       # every cost-to-go singular: the fallback
            problem = qp.BoxLQ(**{**problem.__dict__, "Hz": np.zeros_like(problem.Hz)})
    else:
        problem = random_ltv_problem(seed, n=6, m=3, N=N, terminal="no terminal" not in kind)
    sigma, rhs = _draws(problem, 100 + seed)
    fast = _step(problem, block, sigma, rhs, True)
    reference = _step(problem, block, sigma, rhs, False)
    for a, b, name in zip(fast, reference, ("dz", "du", "dlam"), strict=True):
        assert _relative(a, b) <= rtol, name


@pytest.mark.parametrize("pattern", ["some", "whole blocks", "all"])
@pytest.mark.parametrize("kind", ["lti", "ltv"])
def test_the_pinned_inputs_of_an_active_set_step_agree(kind, pattern):
    # The active-set steps pin inputs with a 1e100 barrier diagonal, which the compiled
    # factorization leaves out of the blocks (a zero step) and the reference keeps as a
    # pivot: the same step to rounding, and the same feedback gains.
    if kind == "lti":
        problem = random_problem(3, n=6, m=3, N=60, terminal=True)
    else:
        problem = random_ltv_problem(4, n=6, m=3, N=60)
    sigma, rhs = _draws(problem, 7)
    pinned = np.random.default_rng(8).random(sigma.shape) < 0.4
    if pattern == "whole blocks":
        pinned[10:20] = pinned[35:] = True
    elif pattern == "all":
        pinned[:] = True
    sigma[pinned] = qp._PINNED
    cond = qp.Condenser.for_problem(problem, 10)
    HN = None if problem.terminal is None else problem.terminal[0]
    fast, reference = (cond.factor(sigma, HN, compiled=c) for c in (True, False))
    steps = fast.solve(*rhs), reference.solve(*rhs)
    for a, b in zip(*steps, strict=True):             # (with every input pinned, du is ~1e-95)
        assert np.max(np.abs(a - b)) <= 1e-12 * max(np.max(np.abs(b)), 1.0)
    assert np.all(steps[0][1][pinned] == 0.0)
    for a, b in zip(fast.K, reference.K, strict=True):
        assert np.max(np.abs(a - b)) <= 1e-12 * max(np.max(np.abs(b)), 1.0)


@pytest.mark.parametrize("block", [1, 3, qp.BLOCK_VARYING, qp.BLOCK_INVARIANT])
@pytest.mark.parametrize("kind", ["lti terminal", "ltv", "ltv shared stages"])
def test_a_second_input_part_agrees_with_the_reference_and_a_fresh_solve(kind, block):
    # The corrector's solve (Factorization.resolve) reuses the block terms of the last
    # (rz, rp): it must give the reference's step and the step of a full solve.
    N = 97
    if kind == "lti terminal":
        problem = random_problem(13, n=6, m=3, N=N, terminal=True)
    else:
        problem = random_ltv_problem(14, n=6, m=3, N=N)
        if kind == "ltv shared stages":          # the models shared, only the block Hessians vary
            problem = qp.BoxLQ(**{**problem.__dict__, "Phi": problem.Phi[0], "Gamma": problem.Gamma[0],
                                  "Hz": problem.Hz[0]})
    sigma, rhs = _draws(problem, 15)
    ru2 = np.random.default_rng(16).normal(size=rhs[1].shape)
    cond = qp.Condenser.for_problem(problem, block)
    HN = None if problem.terminal is None else problem.terminal[0]
    fast, reference = (cond.factor(sigma, HN, compiled=c) for c in (True, False))
    for fac in (fast, reference):
        with pytest.raises(ValueError, match="resolve needs an earlier solve"):
            fac.resolve(ru2)
        fac.solve(*rhs)
    again = fast.resolve(ru2)
    fresh = fast.solve(rhs[0], ru2, rhs[2])
    expected = reference.resolve(ru2)
    for a, b, c in zip(again, fresh, expected, strict=True):
        assert _relative(a, c) <= 1e-12
        np.testing.assert_array_equal(a, b)         # the same kernels on the same terms


@pytest.mark.parametrize("kind", ["lti", "ltv"])
def test_whole_solves_take_the_same_iterations_to_the_same_answer(kind):
    if kind == "lti":
        problem = random_problem(4, n=6, m=3, N=300, terminal=True)
    else:
        problem = random_ltv_problem(5, n=6, m=3, N=300)
    fast = qp.solve(problem, tol=1e-10, compiled=True)
    reference = qp.solve(problem, tol=1e-10, compiled=False)
    assert fast.converged and reference.converged
    # Same path of iterates (to rounding), so the same iteration count and inputs; the
    # costates are only as unique as the dual residual at tol, and are compared per
    # Newton step above.
    assert fast.iterations == reference.iterations
    assert _relative(fast.u, reference.u) <= 1e-9
    f_fast, f_ref = problem.objective(fast.z, fast.u), problem.objective(reference.z, reference.u)
    assert abs(f_fast - f_ref) <= 1e-12 * abs(f_ref)
    assert max(fast.residual, reference.residual) <= 1e-10


def test_windows_share_their_condensed_blocks_without_changing_them():
    # A window condensed from the whole problem's block store equals one condensed anew,
    # also after the store condensed more blocks for later windows (every residue of the
    # block length, the last window shrinking).
    full = random_ltv_problem(6, n=6, m=3, N=80, terminal=False)
    sol = None
    for k in [*range(0, 12), *range(30, 42)]:
        window = full.window(k, min(k + 40, 80), full.z0)
        if k == 30:
            sol = None                                     # not the next window: a cold start
        stored = qp.solve(window, tol=1e-10, warm=None if sol is None else qp.shift(sol, window))
        fresh = qp.solve(window, tol=1e-10, warm=None if sol is None else qp.shift(sol, window),
                         condenser=qp.Condenser(window.Phi, window.Gamma, window.Hz, window.Hu,
                                                qp.BLOCK_VARYING))
        np.testing.assert_array_equal(stored.u, fresh.u)
        np.testing.assert_array_equal(stored.lam, fresh.lam)
        sol = stored


def test_a_bad_compiled_argument_is_refused():
    problem = random_problem(9)
    with pytest.raises(ValueError, match="compiled must be True, False or None"):
        qp.solve(problem, compiled="yes")


_WITHOUT = textwrap.dedent("""
    import sys, warnings
    {prelude}
    import numpy as np
    from r50lib import _qp_kernel, qp
    problem = qp.BoxLQ(Phi=np.array([[1.0, 0.1], [0.0, 1.0]]), Gamma=np.array([[0.0], [0.1]]),
                       z0=np.array([1.0, 0.0]), Hz=np.eye(2), hz=np.zeros((30, 2)), Hu=np.eye(1),
                       lower=-np.ones(1), upper=np.ones(1))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = qp.solve(problem, tol=1e-10)
        second = qp.solve(problem, tol=1e-10)
    notes = [str(w.message) for w in caught if "reference path" in str(w.message)]
    try:
        qp.solve(problem, compiled=True)
        refused = "no"
    except ValueError as exc:
        refused = str(exc)
    print(qp._KERNELS.usable(), first.converged and second.converged, len(notes))
    print(notes[0] if notes else "")
    print(refused)
""")


@pytest.mark.slow
@pytest.mark.parametrize("how", ["variable", "import fails"])
def test_without_numba_the_reference_path_solves_and_says_so_once(how):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    env.pop("R50LIB_NO_NUMBA", None)
    prelude = ""
    if how == "variable":
        env["R50LIB_NO_NUMBA"] = "1"
    else:
        prelude = "sys.modules['numba'] = None   # import numba now raises ImportError"
    out = subprocess.run([sys.executable, "-c", _WITHOUT.format(prelude=prelude)], env=env,
                         capture_output=True, text=True, timeout=300, check=True).stdout.splitlines()
    assert out[0] == "False True 1"
    assert "slower NumPy reference path" in out[1]
    assert ("R50LIB_NO_NUMBA" if how == "variable" else "numba cannot be imported") in out[1]
    assert "compiled=True needs the compiled kernels" in out[2]


_LAZY = textwrap.dedent("""
    import sys
    import numpy as np
    import r50lib
    from r50lib import bounded, mpc_tracker, qp
    loaded = []
    loaded.append("numba" in sys.modules or "r50lib._qp_kernel" in sys.modules)
    problem = qp.BoxLQ(Phi=np.array([[1.0, 0.1], [0.0, 1.0]]), Gamma=np.array([[0.0], [0.1]]),
                       z0=np.array([1.0, 0.0]), Hz=np.eye(2), hz=np.zeros((30, 2)), Hu=np.eye(1),
                       lower=-np.ones(1), upper=np.ones(1))
    reference = qp.solve(problem, tol=1e-10, compiled=False)
    loaded.append("numba" in sys.modules or "r50lib._qp_kernel" in sys.modules)
    compiled = qp.solve(problem, tol=1e-10)
    loaded.append("numba" in sys.modules and "r50lib._qp_kernel" in sys.modules)
    print(*loaded, reference.converged and compiled.converged)
""")


@pytest.mark.slow
def test_numba_is_loaded_at_the_first_compiled_solve_only():
    # Importing the package (and the modules that solve box-constrained problems) and
    # solving on the reference path leave numba unloaded; the first default solve loads it.
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    env.pop("R50LIB_NO_NUMBA", None)
    out = subprocess.run([sys.executable, "-c", _LAZY], env=env, capture_output=True, text=True,
                         timeout=300, check=True).stdout.split()
    assert out == ["False", "False", "True", "True"]


def test_the_quick_terminal_check_accepts_and_refuses_as_the_full_one():
    problem = random_problem(10, n=4, m=2, N=8)
    rng = np.random.default_rng(11)
    G = rng.normal(size=(4, 3))
    for HN in (G @ G.T, np.zeros((4, 4)), np.diag([1.0, 0.0, 2.0, 1e-14])):   # PSD, also singular
        got = problem.window(0, 8, problem.z0, (HN, np.zeros(4))).terminal[0]
        np.testing.assert_array_equal(got, 0.5 * (HN + HN.T))
    for HN, why in ((np.diag([1.0, -1e-3, 1.0, 1.0]), "positive semi-definite"),
                    (np.triu(np.ones((4, 4))), "symmetric")):
        with pytest.raises(ValueError, match=f"terminal HN must be {why}"):
            problem.window(0, 8, problem.z0, (HN, np.zeros(4)))


def test_kernels_that_fail_to_compile_leave_the_reference_path(monkeypatch):
    # A numba that imports but cannot compile or run the kernels: probed once, then the
    # reference path, said once.
    def broken(*args):
        raise TypeError("no such signature")

    monkeypatch.setattr(_qp_kernel, "factor", broken)
    monkeypatch.setattr(qp, "_KERNELS", _numba.Kernels(
        "r50lib.qp", "install numba for the compiled block recursion", lambda: _qp_kernel))
    monkeypatch.setattr(_numba, "_warned", set())
    problem = random_problem(12)
    with pytest.warns(RuntimeWarning, match=r"reference path: its compiled kernels fail here "
                                           r"\(TypeError: no such signature\)"):
        sol = qp.solve(problem, tol=1e-10)
    assert sol.converged and not qp._KERNELS.usable()
    expected = qp.solve(problem, tol=1e-10, compiled=False)
    np.testing.assert_array_equal(sol.u, expected.u)


@pytest.mark.parametrize("duals", [True, False])
@pytest.mark.parametrize("kind", ["lti", "lti terminal", "lti some stacked", "lti fortran-ordered",
                                  "ltv", "ltv no terminal"])
def test_the_compiled_residuals_agree_with_the_reference(kind, duals):
    # The compiled residuals (one matrix product per term for shared stage matrices, a
    # loop over the stages otherwise) and convergence measure are the numpy reference's
    # (qp._residuals, qp._kkt_residual), at any point and multipliers.
    if kind == "lti some stacked":                  # stacked and shared arrays mixed
        lti = random_problem(20, n=6, m=3, N=41, terminal=True)
        problem = qp.BoxLQ(**{**lti.__dict__, "Phi": np.tile(lti.Phi, (41, 1, 1)),
                              "Hu": np.tile(lti.Hu, (41, 1, 1)), "lower": np.tile(lti.lower, (41, 1))})
    elif kind == "lti fortran-ordered":             # BoxLQ keeps a column-major stage matrix
        lti = random_problem(24, n=6, m=3, N=41, terminal=True)
        problem = qp.BoxLQ(**{**lti.__dict__, **{k: np.asfortranarray(getattr(lti, k))
                                                 for k in ("Phi", "Gamma", "Hz", "Hu")}})
        assert not problem.Phi.flags.c_contiguous
    elif kind.startswith("lti"):
        problem = random_problem(21, n=6, m=3, N=41, terminal="terminal" in kind)
    else:
        problem = random_ltv_problem(22, n=6, m=3, N=41, terminal="no terminal" not in kind)
    N, (n, m) = problem.steps, problem.Gamma.shape[-2:]
    rng = np.random.default_rng(23)
    u, z, lam = rng.normal(size=(N, m)), rng.normal(size=(N + 1, n)), rng.normal(size=(N + 1, n))
    w = (rng.uniform(size=(N, m)), rng.uniform(size=(N, m))) if duals else (0.0, 0.0)
    fast, res_fast = qp._optimality(problem, u, z, lam, *w, True)
    reference, res_ref = qp._optimality(problem, u, z, lam, *w, False)
    for a, b in zip(fast, reference, strict=True):
        assert _relative(a, b) <= 1e-13
    assert res_fast == pytest.approx(res_ref, rel=1e-13)
    # each part of the measure decides it somewhere: the primal one with a large offset
    # gap, the projected one with inputs far outside the box
    far = z.copy()
    far[5] += 1e3
    assert qp._optimality(problem, u, far, lam, *w, True)[1] == pytest.approx(
        qp._optimality(problem, u, far, lam, *w, False)[1], rel=1e-13)
    for outside in (problem.upper + 1.0 + u ** 2, problem.lower - 1.0 - u ** 2):
        assert qp._optimality(problem, outside, z, lam, *w, True)[1] == pytest.approx(
            qp._optimality(problem, outside, z, lam, *w, False)[1], rel=1e-13)
    # a NaN anywhere is no convergence
    bad = lam.copy()
    bad[7, 2] = np.nan
    assert np.isnan(qp._optimality(problem, u, z, bad, *w, True)[1])


@pytest.mark.parametrize("kind", ["lti terminal", "lti pinned", "ltv"])
def test_the_feedback_gains_formed_when_asked_agree_with_the_reference(kind):
    # The compiled path solves with F_UU and F_Us only; K = F_UU^-1 F_Us is formed for the
    # cold start's tracking (qp._track), and equals the reference's (zero rows, to
    # rounding, for pinned inputs).
    if kind.startswith("lti"):
        problem = random_problem(31, n=6, m=3, N=47, terminal=True)
    else:
        problem = random_ltv_problem(32, n=6, m=3, N=47)
    sigma, _ = _draws(problem, 33)
    if kind == "lti pinned":
        sigma[np.random.default_rng(34).uniform(size=sigma.shape) < 0.3] = qp._PINNED
    cond = qp.Condenser.for_problem(problem, 5)
    HN = None if problem.terminal is None else problem.terminal[0]
    fast, reference = (cond.factor(sigma, HN, compiled=c) for c in (True, False))
    assert len(fast.K) == len(reference.K) == 2          # 9 blocks of 5 and one of 2
    for a, b in zip(fast.K, reference.K, strict=True):
        assert a.shape == b.shape
        assert _relative(a, b) <= 1e-12


@pytest.mark.parametrize("root", ["definite", "nearly singular", "zero rows"])
@pytest.mark.parametrize("kind", ["lti", "ltv"])
def test_a_triangular_root_and_any_other_root_of_the_cost_to_go_agree(kind, root):
    # The compiled factorization takes a triangular root's product by a triangular product
    # (dtrmm) and any other root's by a general one: a cost-to-go after the last block
    # given by its triangular root R or by Q R (Q orthogonal, the same R' R) must give the
    # same step as each other and as the reference, also when R is nearly singular or has
    # zero rows (a singular cost-to-go).
    n, m, N = 6, 3, 47
    if kind == "lti":
        problem = random_problem(41, n=n, m=m, N=N)
    else:
        problem = random_ltv_problem(42, n=n, m=m, N=N, terminal=False)
    rng = np.random.default_rng(43)
    R = np.triu(rng.normal(size=(n, n)))
    R[range(n), range(n)] = np.abs(R[range(n), range(n)]) + 0.5
    if root == "nearly singular":
        R[range(2, 5), range(2, 5)] = [1e-7, 1e-9, 1e-8]
    elif root == "zero rows":
        R[[1, 4]] = 0.0
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    general = Q @ R
    assert np.any(np.tril(general, -1) != 0.0)
    sigma, rhs = _draws(problem, 44)
    cond = qp.Condenser.for_problem(problem, 5)
    steps = [qp.Factorization(cond._groups(N), sigma, compiled=compiled, terminal_root=r)
             for r, compiled in ((R, True), (general, True), (R, False))]
    triangular, other, reference = (f.solve(*rhs) for f in steps)
    for a, b, c in zip(triangular, other, reference, strict=True):
        assert _relative(a, c) <= 1e-12
        assert _relative(b, c) <= 1e-12
    for f in steps[:2]:
        assert _relative(f.P, steps[2].P) <= 1e-12
