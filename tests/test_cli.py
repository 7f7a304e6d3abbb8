"""End-to-end tests of ``python -m r50lib reproduce`` (fast settings: dt = 0.025 s)."""

import io
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from r50lib import cli
from r50lib.cases import load_cases, run_case

# receding horizon (the slowest method, tested in test_bounded.py) is left out here
FAST_METHODS = ("optimal", "saturated", "lqr")
FAST_DT = "0.025"   # 40 Hz: the sampled-data loops are still stable (they are not at 25 Hz)
ROW_COLUMNS = ["case", "method", "mse_vx", "mse_vy", "mse_vz", "mse_n", "mse_e", "mse_a",
               "max_abs_lat_deg", "max_abs_lon_deg", "max_abs_ped_deg", "max_abs_col_deg",
               "saturated_fraction", "cost", "stable", "dt"]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    stream = io.StringIO()
    rows = cli.reproduce(out, dt=float(FAST_DT), progress=False, stream=stream,
                         methods=FAST_METHODS)
    return out, rows, stream.getvalue()


def test_writes_the_three_outputs(reproduced):
    out, _, _ = reproduced
    assert sorted(p.name for p in out.iterdir()) == ["cases.csv", "figures", "table2.csv"]
    names = sorted(p.name for p in (out / "figures").iterdir())
    assert names == [f"fig{n:02d}.png" for n in range(2, 14)]
    for name in names:
        assert (out / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cases_csv_columns_and_row_order(reproduced):
    out, rows, _ = reproduced
    frame = pd.read_csv(out / "cases.csv")
    assert list(frame.columns) == ROW_COLUMNS
    assert frame["case"].tolist() == [1, 2, 3, 3, 3, 4, 4, 4]
    assert frame["method"].tolist()[2:5] == ["bounded optimum (eqs. 49-56)",
                                             "saturated LQR (eq. 56 with p = Kx)",
                                             "unbounded LQR (eq. 33)"]
    first = frame.groupby("case")["method"].first()
    assert first[1] == first[2] == "unbounded LQR (eq. 33)"
    assert first[3] == first[4] == "bounded optimum (eqs. 49-56)"
    # the bounded rows respect the limits of eqs. (45)-(48), and the optimum is stable
    sat = frame[frame["case"] >= 3].iloc[[0, 1, 3, 4]]
    assert frame[frame["method"].str.startswith("bounded")]["stable"].all()
    limits = {"lat": 5, "lon": 5, "ped": 22, "col": 10}
    for name, limit in limits.items():
        assert (sat[f"max_abs_{name}_deg"] <= limit * (1 + 1e-9)).all()
    pd.testing.assert_frame_equal(frame, rows, check_dtype=False)


def test_cases_csv_values_are_a_plain_simulation(reproduced):
    out, _, _ = reproduced
    frame = pd.read_csv(out / "cases.csv")
    sim = run_case(load_cases()[1], float(FAST_DT))["lqr"]
    ours = frame.loc[0, ["mse_vx", "mse_vy", "mse_vz", "mse_n", "mse_e", "mse_a"]]
    np.testing.assert_allclose(ours.to_numpy(float), sim.mse().to_numpy(), rtol=1e-12)


def test_table2_has_the_paper_and_ours(reproduced):
    out, _, text = reproduced
    t2 = pd.read_csv(out / "table2.csv")
    assert list(t2.columns) == ["case", "source", "method", "frame", "mse_vx", "mse_vy",
                                "mse_vz", "mse_n", "mse_e", "mse_a"]
    assert list(zip(t2["case"], t2["source"], t2["frame"], strict=True)) == [
        (1, "paper", "local"), (1, "r50lib", "local"), (1, "r50lib", "body"),
        (1, "r50lib", "inertial"),
        (2, "r50lib", "local"), (2, "r50lib", "body"), (2, "r50lib", "inertial"),
        (3, "paper", "local"), (3, "r50lib", "local"), (3, "r50lib", "body"),
        (3, "r50lib", "inertial"),
        (4, "r50lib", "local"), (4, "r50lib", "body"), (4, "r50lib", "inertial")]
    paper1 = t2[(t2["case"] == 1) & (t2["source"] == "paper")].iloc[0]
    assert paper1["mse_e"] == 2043 and paper1["mse_a"] == 771
    assert "Table 2" in text
    verdicts = [line for line in text.splitlines() if line.startswith("Case ")]
    assert [v.split(" ")[1] for v in verdicts] == ["1", "2", "3", "4"]


def test_refuses_a_non_empty_folder_without_force(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    assert cli.main(["reproduce", "--out", str(tmp_path), "--dt", FAST_DT]) == 2
    assert "not empty" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


def test_force_writes_into_a_non_empty_folder(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    assert cli.main(["reproduce", "--out", str(tmp_path), "--dt", FAST_DT, "--force",
                     "--no-progress", "--methods", "lqr", "saturated"]) == 0
    assert (tmp_path / "keep.txt").read_text() == "mine"
    assert (tmp_path / "cases.csv").is_file()


@pytest.mark.parametrize("dt", ["0", "-0.01", "0.5", "nan"])
def test_rejects_dt_before_writing(tmp_path, capsys, dt):
    out = tmp_path / "new"
    assert cli.main(["reproduce", "--out", str(out), "--dt", dt]) == 2
    assert "dt" in capsys.readouterr().err
    assert not out.exists()


def test_rejects_a_file_as_out(tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("x")
    assert cli.main(["reproduce", "--out", str(target)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_module_entry_point():
    done = subprocess.run([sys.executable, "-m", "r50lib", "reproduce", "--help"],
                          capture_output=True, text=True, check=True)
    assert "--force" in done.stdout and "--dt" in done.stdout


def test_rejects_methods_that_leave_a_case_empty(tmp_path):
    out = tmp_path / "new"
    with pytest.raises(ValueError, match="methods"):
        cli.reproduce(out, methods=("mpc",), progress=False)
    with pytest.raises(ValueError, match="methods"):
        cli.reproduce(out, methods=("lqr", "simplex"), progress=False)
    assert not out.exists()
