"""tiltopt.simulate: the same run as `tiltopt simulate` (summary.json, trajectory.csv)."""
import csv

import numpy as np
import pytest

import tiltopt
from conftest import PAPER, read_json, run_cli


@pytest.mark.parametrize("name", ["line_continuous_T2_modified.yaml", "setpoint_rho0.65_conventional.yaml"])
def test_summary_equals_the_clis_summary_json(tmp_path, name):
    run_cli("simulate", PAPER / name, "--out", tmp_path)
    expected = read_json(tmp_path / "summary.json")
    r = tiltopt.simulate(PAPER / name)
    assert r.status == expected["status"] == "ok"
    assert set(r.summary) == set(expected)
    for key, value in expected.items():
        if key == "wall_time_s":
            continue
        # The same library code on the same config: equal to the last bit (the JSON keeps
        # 17 significant digits).
        assert r.summary[key] == value, key


def test_trajectory_equals_the_clis_trajectory_csv(tmp_path):
    config = PAPER / "circle_fixed_modified.yaml"
    run_cli("simulate", config, "--set", "sim.duration=5", "--set", "sim.settle_time=1", "--out", tmp_path)
    with open(tmp_path / "trajectory.csv") as f:
        rows = list(csv.reader(f))
    names = [c.split("[")[0] for c in rows[0]]
    r = tiltopt.simulate(config, set=["sim.duration=5", "sim.settle_time=1"])
    assert list(r.trajectory) == names
    assert r.units["t"] == "s" and r.units["e_X"] == "m"
    data = np.array(rows[1:], dtype=float)
    for j, name in enumerate(names):
        # trajectory.csv prints 10 significant digits.
        np.testing.assert_allclose(r.trajectory[name], data[:, j], rtol=1e-9, atol=1e-300)
    assert len(r.trajectory["t"]) == 501  # every output.interval = 0.01 s, both ends


def test_a_diverged_run_is_a_status_not_an_exception():
    r = tiltopt.simulate(PAPER / "printed_gains.yaml", trajectory=False)
    # README: the printed gains violate (38); the attitude passes sim.max_attitude at
    # t = 0.436 s (RK4 at 0.2 ms). The run notices it at the end of the step that crosses,
    # at most one step later (the default dop853 at 0.440 s, dopri5 at 0.457 s: the steps
    # are short in the diverging transient, 0.05 s bounds them).
    assert r.status == "diverged"
    assert r.summary["status"] == "diverged"
    assert 0.435 < r.summary["t_end"] <= 0.436 + 0.05
    assert r.cause
    assert r.trajectory is None


def test_config_object_and_set():
    cfg = tiltopt.load_config(PAPER / "line_fixed_modified.yaml")
    a = tiltopt.simulate(cfg, set=["sim.duration=10", "sim.settle_time=5"], trajectory=False)
    cfg.sim.duration = 10
    cfg.sim.settle_time = 5
    b = tiltopt.simulate(cfg, trajectory=False)
    assert a.summary["ise"] == b.summary["ise"]
    assert a.config == cfg
    assert tiltopt.simulate({"sim": {"duration": 10, "settle_time": 5}}).summary["t_end"] == 10


def test_trajectory_memory_is_bounded():
    # At most output.max_rows rows: the first max_rows - 1 of the whole run's, then its end.
    whole = tiltopt.simulate(set=["sim.duration=2", "sim.settle_time=0"])
    assert whole.summary["trajectory_truncated"] is False
    assert len(whole.trajectory["t"]) == 201  # 0, 0.01, ..., 2
    r = tiltopt.simulate(set=["sim.duration=2", "sim.settle_time=0", "output.max_rows=10"])
    assert r.summary["trajectory_truncated"] is True
    assert list(r.trajectory["t"][:9]) == list(whole.trajectory["t"][:9])
    assert r.trajectory["t"][-1] == r.summary["t_end"] == 2
    assert len(r.trajectory["t"]) == 10
