"""Long calls release the GIL: another Python thread runs while they run.

No clock is read (conftest.interrupt_from_a_python_thread): a second Python thread has to
run 200 loop turns during the call, then stops it with SIGINT. With the GIL held for the
whole call, the thread cannot run until the call has ended by itself, and the call returns
instead of raising KeyboardInterrupt.
"""
import tiltopt
from conftest import interrupt_from_a_python_thread

# 8e6 RK4 steps (5 ms): several seconds uninterrupted, where the thread needs ~0.2 s.
LONG = ["sim.duration=40000", "sim.settle_time=0"]


def test_python_runs_while_simulate_runs():
    interrupt_from_a_python_thread(lambda: tiltopt.simulate(set=LONG, trajectory=False))


def test_python_runs_while_sweep_runs():
    # 400 points of 30,000 steps each.
    interrupt_from_a_python_thread(lambda: tiltopt.sweep(
        set=["sim.duration=150"], params={"gait.rho": "0:0.0015:0.6"}, jobs=2))
