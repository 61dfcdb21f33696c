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


def without_timings(d):
    """A summary.json without its wall times (the only entries that differ between runs)."""
    if isinstance(d, dict):
        return {k: without_timings(v) for k, v in d.items() if k != "wall_time_s"}
    if isinstance(d, list):
        return [without_timings(v) for v in d]
    return d


def test_equals_the_clis_summary_json(tmp_path):
    run_cli("optimize", *sum((["--set", s] for s in SHORT), []), "--out", tmp_path / "cli")
    expected = read_json(tmp_path / "cli" / "summary.json")
    summary, best = tiltopt.optimize(set=SHORT, jobs=2, out=tmp_path / "py")
    # The same result files; the CLI's lock file (.tiltopt.lock) is no result.
    def results(d):
        return sorted(n for n in os.listdir(d) if not n.startswith("."))
    assert results(tmp_path / "py") == results(tmp_path / "cli")
    # Results do not depend on the thread count (multistart.h): equal but the timings, the
    # held-out verification on the problem's verify.samples plants included.
    assert without_timings(summary) == without_timings(expected)
    assert summary["verification"]["samples"] == 4
    assert without_timings(read_json(tmp_path / "py" / "summary.json")) == without_timings(expected)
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


# PROBLEM's 12 COBYLA evaluations on the nominal plant alone end on a point less robust than
# its start (the RuntimeWarning); what this test checks is the dict and the refused out.
@pytest.mark.filterwarnings("ignore:tiltopt.optimize:RuntimeWarning")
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
    # Interrupted: no held-out flights, as the command.
    assert "verification" not in result.summary


def test_warns_when_the_design_flies_only_through_its_integration_error(tmp_path):
    # rk4 at h = 25 ms, one evaluation: the best point is the initial one, and its nominal ise
    # under the reference integrator (dopri5 at rtol = atol = 3e-7, steps up to 0.05 s;
    # verification.h) differs from the problem's own by more than 1 % (checked below by two
    # simulations of the test's own), so the command prints a WARNING and Python warns.
    coarse = ["solver.max_evaluations=1", "config.sim.duration=10", "config.sim.settle_time=5",
              "uncertainty.samples=0", "verify.samples=2", "config.sim.step=0.025"]
    with pytest.warns(RuntimeWarning, match="integration error is part of its result") as w:
        summary, best = tiltopt.optimize(set=coarse, jobs=1, out=tmp_path / "py")
    assert str(w[0].message) == "tiltopt.optimize: " + summary["verification"]["warning"]
    cli = run_cli("optimize", *sum((["--set", s] for s in coarse), []), "--out", tmp_path / "cli")
    assert "WARNING      " + summary["verification"]["warning"] in cli.stdout
    posed = tiltopt.simulate(best, trajectory=False).summary["ise"]
    refined = tiltopt.simulate(best, trajectory=False, set=[
        "sim.integrator=dopri5", "sim.rtol=3e-7", "sim.atol=3e-7", "sim.max_step=0.05"]).summary["ise"]
    assert posed == pytest.approx(summary["best_objective"], rel=1e-12)
    assert abs(refined / posed - 1) > 0.01


def test_claims_its_out_as_the_command(tmp_path):
    # Another tiltopt (here this test, holding the flock the command takes) writes into the
    # directory: refused, nothing written; the lock file is the holder's.
    import fcntl
    busy = tmp_path / "busy"
    busy.mkdir()
    with open(busy / ".tiltopt.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(ValueError, match="another tiltopt"):
            tiltopt.optimize(set=SHORT, jobs=1, out=busy)
    assert sorted(os.listdir(busy)) == [".tiltopt.lock"]
    # A run records what it wrote (for the next run's --force), and leaves no lock file.
    out = tmp_path / "out"
    tiltopt.optimize(set=SHORT, jobs=1, out=out)
    with open(out / ".tiltopt-results") as f:
        recorded = sorted(f.read().split())
    assert recorded == sorted(n for n in os.listdir(out) if not n.startswith("."))
    assert not (out / ".tiltopt.lock").exists()
