"""Tests of r50lib.model: the appendix matrix against hand-computed entries."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from r50lib import derivation, model, tracking

CSV = model.PARAMETER_FILE


def idx(name):
    return model.STATE_NAMES.index(name)


def jdx(name):
    return model.INPUT_NAMES.index(name)


@pytest.fixture(scope="module")
def table():
    return pd.read_csv(CSV).set_index("name")


def test_table3_values_exactly_as_printed(table):
    # Paper Table 3, hover and cruise columns.
    printed = {
        "B_lat": (0.14, 0.124), "B_lon": (0.0138, 0.02), "A_lat": (0.0313, 0.0265),
        "A_lon": (-0.1, -0.0837), "Z_col": (-45.8, -60.3), "M_col": (0, 6.98),
        "N_col": (-3.33, 0), "N_ped": (33.1, 26.4), "D_lat": (0.273, 0.29),
        "C_lon": (-0.259, -0.225), "Y_ped": (0, 11.23), "tau_p": (0.0991, 0.0589),
        "tau_f": (0.046, 0.0346), "h_cg": (-0.411, -0.321), "tau_s": (0.342, 0.259),
    }
    for name, (hover, cruise) in printed.items():
        assert table.loc[name, "hover"] == hover
        assert table.loc[name, "cruise"] == cruise
        assert table.loc[name, "basis"] == "paper Table 3"


def test_every_row_has_a_known_basis(table):
    assert set(table["basis"]) <= {"paper Table 3", "recalled", "theory", "derived", "assumption"}
    assert table["note"].str.len().min() > 0


def test_derived_and_theory_values(table):
    g = table.loc["g", "hover"]
    for cond in ("hover", "cruise"):
        assert table.loc["N_rfb", cond] == -table.loc["N_ped", cond]
        assert table.loc["X_a", cond] == -g
        assert table.loc["Y_b", cond] == g


def test_cruise_recalled_values_are_reported_as_assumption():
    hover = model.parameters("hover")
    cruise = model.parameters("cruise")
    assert hover.loc["L_b", "basis"] == "recalled"
    assert cruise.loc["L_b", "basis"] == "assumption"
    assert cruise.loc["L_b", "value"] == hover.loc["L_b", "value"] == 166
    assert cruise.loc["B_lat", "basis"] == "paper Table 3"
    assert list(cruise.columns) == ["value", "unit", "basis", "note"]


def test_hand_computed_entries_cruise():
    A, B = model.matrices("cruise")
    tau_f, tau_s, g = 0.0346, 0.259, 32.174
    # Fuselage rows as printed.
    assert A[idx("u"), idx("theta")] == -g
    assert A[idx("v"), idx("phi")] == g
    assert A[idx("p"), idx("b")] == 166
    assert A[idx("q"), idx("a")] == 82.6
    assert B[idx("q"), jdx("delta_col")] == 6.98
    assert B[idx("v"), jdx("delta_ped")] == 11.23
    # Rotor row a: appendix row 7 is tau_f a_dot (erratum 6).
    assert A[idx("a"), idx("q")] == pytest.approx(-1.0)
    assert A[idx("a"), idx("a")] == pytest.approx(-1 / tau_f)
    assert A[idx("a"), idx("b")] == pytest.approx(-0.189 / tau_f)
    assert A[idx("a"), idx("c")] == pytest.approx(0.644 / tau_f)
    assert B[idx("a"), jdx("delta_lon")] == pytest.approx(-0.0837 / tau_f)
    assert B[idx("b"), jdx("delta_lat")] == pytest.approx(0.124 / tau_f)
    assert A[idx("b"), idx("d")] == pytest.approx(0.714 / tau_f)
    # Stabilizer bar rows divided by tau_s.
    assert A[idx("c"), idx("c")] == pytest.approx(-1 / tau_s)
    assert B[idx("c"), jdx("delta_lon")] == pytest.approx(-0.225 / tau_s)
    assert B[idx("d"), jdx("delta_lat")] == pytest.approx(0.29 / tau_s)
    # Yaw: N_rfb = -N_ped, r_fb row with +K_rfb (erratum 5).
    assert A[idx("r"), idx("r_fb")] == -26.4
    assert B[idx("r"), jdx("delta_ped")] == 26.4
    assert A[idx("r_fb"), idx("r_fb")] == -8.26
    assert A[idx("r_fb"), idx("r")] == 2.16
    # psi_dot = r and nothing else.
    row = np.zeros(14)
    row[idx("r")] = 1.0
    np.testing.assert_array_equal(A[idx("psi")], row)
    np.testing.assert_array_equal(B[idx("psi")], 0.0)
    # psi feeds nothing (heading does not enter the linear dynamics).
    np.testing.assert_array_equal(A[:, idx("psi")], 0.0)


def test_hover_differs_only_in_table3_entries():
    Ah, Bh = model.matrices("hover")
    assert Ah[idx("a"), idx("a")] == pytest.approx(-1 / 0.046)
    assert Bh[idx("q"), jdx("delta_col")] == 0.0
    assert Bh[idx("r"), jdx("delta_col")] == -3.33


def test_r50_is_named_statespace():
    sys = model.r50("cruise")
    assert sys.nstates == 14 and sys.ninputs == 4 and sys.noutputs == 14
    assert list(sys.state_labels) == list(model.STATE_NAMES)
    assert list(sys.input_labels) == list(model.INPUT_NAMES)
    np.testing.assert_array_equal(sys.C, np.eye(14))


@pytest.mark.parametrize("condition", model.CONDITIONS)
def test_modes_character(condition):
    table = model.modes(model.r50(condition))
    # 14 eigenvalues: complex pairs listed once.
    assert (1 + (table["imag"] > 0)).sum() == 14
    unstable = table[table["real"] > 1e-9]
    # A slow unstable oscillation and the heading integrator.
    assert len(unstable) == 1 and unstable["imag"].iloc[0] > 0 and unstable["wn"].iloc[0] < 1
    assert ((table["wn"] < 1e-12) & (table["dominant"] == "psi")).sum() == 1
    # Fast rotor-fuselage modes are damped.
    fast = table[table["wn"] > 15]
    assert len(fast) >= 1 and (fast["zeta"] > 0.9).all()


@pytest.mark.parametrize("condition", model.CONDITIONS)
def test_stabilizable_by_pbh(condition):
    A, B = model.matrices(condition)
    assert model.is_stabilizable(A, B)


def test_pbh_detects_uncontrollable_unstable_mode():
    A = np.diag([1.0, -2.0])
    B = np.array([[0.0], [1.0]])
    assert not model.is_stabilizable(A, B)
    np.testing.assert_allclose(model.uncontrollable_modes(A, B), [1.0])
    # An uncontrollable *stable* mode is fine.
    assert model.is_stabilizable(np.diag([2.0, -1.0]), B[::-1])


def test_pbh_table_of_the_misprinted_eq_42():
    # NOTES erratum 1: as printed, one of the four modes at 0 (e_z + eta phi) is
    # uncontrollable: rank deficit 1, distance at rounding level (~1e-15 of a norm ~170);
    # corrected, the same eigenvalue is 0.7 from losing rank
    plant = model.r50("cruise")
    A_pr, B = derivation.augment_as_printed(plant, 5.0)
    A_ok, _ = tracking.augment(plant, 5.0)
    for A, deficit in ((A_pr, 1), (A_ok, 0)):
        table = model.pbh_test(A, B)
        at_zero = table[np.abs(table["eigenvalue"]) < 1e-12]
        assert len(at_zero) == 4 and (at_zero["rank_deficit"] == deficit).all()
        assert list(table.columns) == ["eigenvalue", "distance", "bound", "rank_deficit",
                                       "controllable"]
        assert (table["controllable"] == (table["distance"] > table["bound"])).all()
    assert model.pbh_test(A_pr, B)["distance"].min() < 1e-12
    assert model.pbh_test(A_ok, B)["distance"].min() > 0.5
    np.testing.assert_allclose(model.uncontrollable_modes(A_pr, B), 0.0, atol=1e-12)


def test_unknown_condition():
    with pytest.raises(ValueError, match="condition"):
        model.r50("landing")


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="path"):
        model.parameters(path=tmp_path / "nope.csv")


def test_missing_column(tmp_path):
    bad = tmp_path / "p.csv"
    pd.read_csv(CSV).drop(columns="basis").to_csv(bad, index=False)
    with pytest.raises(ValueError, match="basis"):
        model.parameters(path=bad)


def test_missing_parameter(tmp_path):
    bad = tmp_path / "p.csv"
    table = pd.read_csv(CSV)
    table[table["name"] != "L_b"].to_csv(bad, index=False)
    with pytest.raises(ValueError, match="L_b"):
        model.r50(path=bad)


def test_non_numeric_value(tmp_path):
    bad = tmp_path / "p.csv"
    table = pd.read_csv(CSV, dtype=str)
    table.loc[table["name"] == "M_a", "cruise"] = "eighty"
    table.to_csv(bad, index=False)
    with pytest.raises(ValueError, match="M_a"):
        model.r50("cruise", path=bad)


def test_n_rfb_must_follow_n_ped(tmp_path):
    bad = tmp_path / "p.csv"
    table = pd.read_csv(CSV)
    table.loc[table["name"] == "N_ped", "hover"] = 30.0     # N_rfb left at -33.1
    table.to_csv(bad, index=False)
    with pytest.raises(ValueError, match="N_rfb"):
        model.r50("cruise", path=bad)


@pytest.mark.parametrize("name, value", [
    ("tau_f", 0.0), ("tau_s", -0.259), ("tau_f", 1e-300), ("tau_s", 1e300), ("tau_p", 0.0),
    ("tau_f", 1e-4), ("tau_s", 11.0),
])
def test_time_constants_out_of_range_are_refused(tmp_path, name, value):
    # eqs. (8)-(13) divide by tau_f and tau_s: zero used to raise ZeroDivisionError
    bad = tmp_path / "p.csv"
    table = pd.read_csv(CSV)
    table.loc[table["name"] == name, "cruise"] = value
    table.to_csv(bad, index=False)
    with pytest.raises(ValueError, match=rf"{name} = .* time constants must be in \[0.001, 10\] s"):
        model.r50("cruise", path=bad)


def test_time_constants_at_the_edges_of_the_range_are_accepted(tmp_path):
    own = tmp_path / "p.csv"
    table = pd.read_csv(CSV)
    table.loc[table["name"] == "tau_f", "cruise"] = model.TIME_CONSTANT_RANGE[0]
    table.loc[table["name"] == "tau_s", "cruise"] = model.TIME_CONSTANT_RANGE[1]
    table.to_csv(own, index=False)
    A, _ = model.matrices("cruise", path=own)
    assert A[idx("a"), idx("a")] == -1.0 / model.TIME_CONSTANT_RANGE[0]
    assert A[idx("c"), idx("c")] == -1.0 / model.TIME_CONSTANT_RANGE[1]


@pytest.mark.parametrize("name, value", [
    ("g", 0.0), ("g", -32.174), ("X_a", 32.174), ("Y_b", -32.174), ("Z_col", 45.8),
    ("K_rfb", 8.26), ("K_rfb", 0.0),
])
def test_physically_fixed_signs_are_refused_when_wrong(tmp_path, name, value):
    bad = tmp_path / "p.csv"
    table = pd.read_csv(CSV)
    table.loc[table["name"] == name, "hover"] = value
    table.to_csv(bad, index=False)
    with pytest.raises(ValueError, match=rf"column 'hover' has {name} = {value:g}; {name} must "
                                         rf"be [<>] 0 \("):
        model.r50("hover", path=bad)


@pytest.mark.parametrize("content, match", [
    ("", "is empty; it must be a parameter file"),
    ('name,hover\n"g,1\n', "is not a readable CSV table .*; it must be a parameter file"),
    ("name,hover,cruise\ng,1,1\nX_u,1,2,3,4\n", r"not a readable CSV table \(Error tokenizing"),
])
def test_empty_or_unparsable_parameter_file(tmp_path, content, match):
    bad = tmp_path / "p.csv"
    bad.write_text(content)
    with pytest.raises(ValueError, match=match):
        model.parameters(path=bad)
    bad.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ValueError, match="not a readable CSV table"):
        model.parameters(path=bad)


def test_unknown_parameter_rows_are_refused(tmp_path):
    bad = tmp_path / "p.csv"
    table = pd.read_csv(CSV)
    extra = table[table["name"] == "X_u"].assign(name="X_uu")   # misspelled copy of X_u
    pd.concat([table, extra]).to_csv(bad, index=False)
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['X_uu'\] \(misspelled\?\)"):
        model.r50("cruise", path=bad)


def test_user_file_replaces_a_value(tmp_path):
    own = tmp_path / "p.csv"
    table = pd.read_csv(CSV)
    table.loc[table["name"] == "L_b", ["hover", "cruise"]] = 150.0
    table.to_csv(own, index=False)
    A, _ = model.matrices("hover", path=own)
    assert A[idx("p"), idx("b")] == 150.0


def test_modes_rejects_non_statespace():
    with pytest.raises(ValueError, match="sys"):
        model.modes(np.eye(3))


_FIRST_USE = textwrap.dedent("""
    import sys
    import r50lib
    from r50lib._validation import is_state_space
    heavy = ("control", "scipy.signal", "matplotlib.pyplot", "matplotlib")
    print(*(m in sys.modules for m in heavy), is_state_space(object()), "control" in sys.modules)
    plant = r50lib.r50("hover")
    print(*(m in sys.modules for m in heavy), is_state_space(plant), is_state_space(plant.A))
""")


def test_python_control_is_loaded_at_the_first_model_not_with_the_package():
    # python-control brings scipy.signal and matplotlib.pyplot: seconds that a user of
    # anything else (the truth model, a job's --help) need not wait
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", _FIRST_USE], env=env, capture_output=True,
                         text=True, timeout=300, check=True).stdout.splitlines()
    assert out == ["False False False False False False", "True True True True True False"]
