"""Ctrl-C (SIGINT) stops long calls with KeyboardInterrupt, promptly and cleanly."""
import os
import signal
import threading
import time

import pytest

import tiltopt


def interrupted_after(seconds, call):
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        call()
    timer.join()
    return time.perf_counter() - start


def test_sweep_stops_within_a_batch():
    # 400 points of ~0.1 s each: ~20 s on two threads, stopped after 0.5 s.
    elapsed = interrupted_after(0.5, lambda: tiltopt.sweep(
        set=["sim.duration=150"], params={"gait.rho": "0:0.0015:0.6"}, jobs=2))
    assert elapsed < 5.0, elapsed


def test_simulate_raises_after_the_run():
    # 5000 s of flight (10^6 RK4 steps, ~2 s on an idle core): a 1000 s run (0.4 s) could
    # end before a SIGINT sent after 0.2 s reached it on a loaded machine.
    elapsed = interrupted_after(0.2, lambda: tiltopt.simulate(set=["sim.duration=5000"],
                                                              trajectory=False))
    assert elapsed < 30.0
    # The module is still usable afterwards.
    assert tiltopt.simulate(set=["sim.duration=1", "sim.settle_time=0"]).status == "ok"
