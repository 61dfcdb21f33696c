"""Ctrl-C (SIGINT) stops long calls with KeyboardInterrupt, and the module stays usable.

The signal comes from a second Python thread during the call (conftest), so nothing here
depends on how fast the machine is: each call would run for seconds uninterrupted.
"""
import tiltopt
from conftest import interrupt_from_a_python_thread

DURATION = 40000.0  # s of flight: 8e6 RK4 steps of 5 ms


def test_simulate_stops_at_its_next_step_and_keeps_the_run_so_far():
    caught = interrupt_from_a_python_thread(lambda: tiltopt.simulate(
        set=[f"sim.duration={DURATION}", "sim.settle_time=0"], trajectory=False))
    result = caught.result
    assert result.status == "interrupted", result.status
    # Stopped part-way: the run ended before its duration (it would reach it exactly).
    assert 0.0 <= result.summary["t_end"] < DURATION, result.summary["t_end"]
    # The module is still usable afterwards.
    assert tiltopt.simulate(set=["sim.duration=1", "sim.settle_time=0"]).status == "ok"


def test_sweep_raises_and_the_next_sweep_runs():
    interrupt_from_a_python_thread(lambda: tiltopt.sweep(
        set=["sim.duration=150"], params={"gait.rho": "0:0.0015:0.6"}, jobs=2))
    points = tiltopt.sweep(set=["sim.duration=1", "sim.settle_time=0"],
                           params={"gait.rho": [0.0, 0.3]}, jobs=2)
    assert len(points) == 2


def test_sweep_stops_inside_its_points_and_keeps_their_rows():
    # Two points of DURATION s each, one per thread: uninterrupted, each would end ok at
    # t_end = DURATION. Stopped inside them, each ends 'interrupted' before its duration.
    caught = interrupt_from_a_python_thread(lambda: tiltopt.sweep(
        set=[f"sim.duration={DURATION}", "sim.settle_time=0", "sim.integrator=rk4"],
        params={"gait.rho": [0.1, 0.2]}, jobs=2))
    rows = caught.result
    assert [row["gait.rho"] for row in rows] == [0.1, 0.2]
    for row in rows:
        assert row["status"] == "interrupted", row["status"]
        assert 0.0 <= row["t_end"] < DURATION, row["t_end"]
