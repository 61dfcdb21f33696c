"""tiltopt.optimize: the run of `tiltopt optimize`, from a path or a dict."""
import csv
import os
import signal
import threading

import pytest

import tiltopt
from conftest import SOURCE_DIR, cli_error, read_json, run_cli

# The nominal plant alone (uncertainty.samples=0), so that the objective is best.yaml's ise,
# and a small held-out verification.
SHORT = ["solver.max_evaluations=12", "config.sim.duration=10", "config.sim.settle_time=5",
         "uncertainty.samples=0", "verify.samples=4"]

# problems/default.yaml as a dict (cut to 10 s).
PROBLEM = {
    "config": {"gait": {"type": "cat_trot_continuous", "amplitude": 0.65, "period": 2},
               "controller": {"decoupler": "modified"}, "reference": {"type": "line"},
               "sim": {"duration": 10, "settle_time": 5}},
    "scenarios": [{"name": "line"}],
    "parameters": [{"name": "attitude_k1_rp", "paths": ["controller.attitude.k1[0]", "controller.attitude.k1[1]"],
                    "lower": 10, "upper": 300, "log": True}],
    "objective": [{"metric": "ise", "weight": 1}],
    "constraints": {"routh": {"enabled": True, "margin": 0.001}},
    "solver": {"backend": "nlopt", "algorithm": "cobyla", "max_evaluations": 12},
}


def test_equals_the_clis_summary_json(tmp_path):
    run_cli("optimize", *sum((["--set", s] for s in SHORT), []), "--out", tmp_path / "cli")
    expected = read_json(tmp_path / "cli" / "summary.json")
    summary, best = tiltopt.optimize(set=SHORT, jobs=2, out=tmp_path / "py")
    # The same result files; the CLI's lock file (.tiltopt.lock) is no result.
    def results(d):
        return sorted(n for n in os.listdir(d) if not n.startswith("."))
    assert results(tmp_path / "py") == results(tmp_path / "cli")
    # Results do not depend on the thread count (multistart.h): equal but the timings.
    for key in ("best_objective", "initial_objective", "status", "evaluations", "parameters"):
        assert summary[key] == expected[key], key
    # best_config is best.yaml: simulating it gives the best point's objective (ise).
    assert isinstance(best, tiltopt.Config)
    cli_best = tiltopt.load_config(tmp_path / "cli" / "best.yaml")
    assert best == cli_best
    assert tiltopt.simulate(best, trajectory=False).summary["ise"] == pytest.approx(
        summary["best_objective"], rel=1e-12)


def test_history_is_the_clis_history_csv(tmp_path):
    run_cli("optimize", *sum((["--set", s] for s in SHORT), []), "--out", tmp_path / "cli")
    with open(tmp_path / "cli" / "history.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    history = tiltopt.optimize(set=SHORT, jobs=1).history
    assert list(history) == list(rows[0]), "the columns, in history.csv's order"
    assert len(history["evaluation"]) == len(rows) > 0
    for name, column in history.items():
        expected = [row[name] for row in rows]
        if name == "status":
            assert column == expected
        elif name == "ok":
            assert [str(v).lower() for v in column] == expected
        else:
            # history.csv prints 17 significant digits (round trip): equal as doubles.
            assert [float(v) for v in column] == [float(v) for v in expected], name


def test_problem_as_a_dict_and_refused_out(tmp_path):
    r = tiltopt.optimize(PROBLEM, jobs=1, out=tmp_path)
    assert r.status in ("converged", "max_evaluations")
    assert r.feasible
    assert r.summary["evaluations"] <= 12
    with pytest.raises(ValueError, match="--force"):
        tiltopt.optimize(PROBLEM, out=tmp_path)
    tiltopt.optimize(PROBLEM, out=tmp_path, force=True)


def test_errors_are_the_clis():
    expected = cli_error("optimize", "--set", "solver.max_evaluation=3")
    with pytest.raises(ValueError) as e:
        tiltopt.optimize(set=["solver.max_evaluation=3"])
    assert str(e.value) == expected
    bad = dict(PROBLEM, objective=[{"metric": "ies", "weight": 1}])
    with pytest.raises(ValueError, match=r"^<dict>: key 'objective\[0\].metric'"):
        tiltopt.optimize(bad)


def test_ctrl_c_keeps_the_best_point(tmp_path):
    # An optimize far too long to finish; SIGINT after 1 s from another thread, delivered to
    # the main thread as Ctrl-C would be.
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    with pytest.raises(KeyboardInterrupt) as e:
        tiltopt.optimize(set=["solver.max_evaluations=100000", "solver.ftol_rel=0", "solver.xtol_rel=0"],
                         jobs=1, out=tmp_path)
    timer.join()
    result = e.value.result
    assert result.status == "interrupted"
    assert result.summary["evaluations"] > 0
    assert isinstance(result.best_config, tiltopt.Config)
    assert read_json(tmp_path / "summary.json")["best_objective"] == result.summary["best_objective"]
    assert tiltopt.load_config(tmp_path / "best.yaml") == result.best_config
