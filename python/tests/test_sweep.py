"""tiltopt.sweep: the rows of `tiltopt sweep`'s sweep.csv."""
import csv

import numpy as np
import pytest

import tiltopt
from conftest import PAPER, cli_error, run_cli

CONFIG = PAPER / "line_fixed_modified.yaml"
SHORT = ["sim.duration=10", "sim.settle_time=5"]


def cli_rows(tmp_path, *params):
    args = ["sweep", CONFIG, "--out", tmp_path]
    for s in SHORT:
        args += ["--set", s]
    for p in params:
        args += ["--param", p]
    run_cli(*args)
    with open(tmp_path / "sweep.csv") as f:
        return list(csv.DictReader(f))


def test_rows_equal_the_clis_sweep_csv(tmp_path):
    expected = cli_rows(tmp_path, "gait.rho=0:0.325:0.65", "controller.decoupler=conventional,modified")
    rows = tiltopt.sweep(CONFIG, set=SHORT, params={"gait.rho": "0:0.325:0.65",
                                                    "controller.decoupler": ["conventional", "modified"]})
    assert len(rows) == len(expected) == 6
    assert list(rows[0]) == list(expected[0])  # the same columns, in the same order
    for row, want in zip(rows, expected):
        assert row["status"] == want["status"]
        assert row["controller.decoupler"] == want["controller.decoupler"]
        assert row["gait.rho"] == float(want["gait.rho"])
        for key in want:
            if key not in ("status", "controller.decoupler"):
                # sweep.csv prints %.17g: exact.
                assert row[key] == float(want[key]), key


def test_jobs_do_not_change_the_rows_and_config_objects_sweep_alike():
    cfg = tiltopt.load_config(CONFIG, set=SHORT)
    params = {"controller.attitude.k1": [[60, 60, 60], [30, 30, 30]], "gait.rho": np.array([0.0, 0.65])}
    one = tiltopt.sweep(cfg, params=params, jobs=1)
    two = tiltopt.sweep(CONFIG, set=SHORT, params=params, jobs=2)
    assert one == two
    assert one[0]["controller.attitude.k1"] == [60.0, 60.0, 60.0]


def test_record_array():
    a = tiltopt.sweep(PAPER / "setpoint_rho0_modified.yaml", params={"gait.rho": [0.0, 0.325, 0.65]},
                      as_array=True)
    assert a.shape == (3,)
    np.testing.assert_array_equal(a["gait.rho"], [0.0, 0.325, 0.65])
    assert list(a["status"]) == ["ok"] * 3
    # Fig. 4: no tilt, no steady-state error (B3); B1 (rho = 0.65) |(-0.38, 0.17)| = 0.42 m.
    assert a["sup_error"][0] < 1e-6
    assert abs(a["sup_error"][2] - 0.416) < 0.01


def test_a_diverged_point_is_a_row():
    rows = tiltopt.sweep(PAPER / "printed_gains.yaml", params={"controller.attitude.k3[0]": [50, 5]})
    assert [r["status"] for r in rows][0] == "diverged"


@pytest.mark.parametrize("param", ["gait.perod=1,2", "gait.period=-1,2", "gait.period=1:0:2"])
def test_errors_are_the_clis(param):
    key, spec = param.split("=")
    expected = cli_error("sweep", "--param", param)
    with pytest.raises(ValueError) as e:
        tiltopt.sweep(params={key: spec})
    assert str(e.value) == expected
