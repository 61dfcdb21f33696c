"""Long calls release the GIL: Python keeps running on another thread meanwhile.

Deterministic in what it measures: while simulate runs in a worker thread, the main thread
records the time of every iteration of a Python loop. With the GIL held for the whole call,
the loop cannot run during it, and its longest pause is the whole call (>= 0.5 s here);
with the GIL released it pauses only as long as the scheduler takes the core away.
"""
import threading
import time

import tiltopt

# About 0.5-2 s of simulation on this kind of machine (RK4, 5 ms step).
LONG = ["sim.duration=2000", "sim.settle_time=0"]


def longest_pause_during(call):
    done = threading.Event()
    span = {}

    def worker():
        span["start"] = time.perf_counter()
        call()
        span["end"] = time.perf_counter()
        done.set()

    thread = threading.Thread(target=worker)
    stamps = []
    thread.start()
    while not done.is_set():
        stamps.append(time.perf_counter())
    thread.join()
    inside = [t for t in stamps if span["start"] <= t <= span["end"]]
    edges = [span["start"]] + inside + [span["end"]]
    return max(b - a for a, b in zip(edges, edges[1:])), span["end"] - span["start"]


def test_python_runs_while_simulate_runs():
    pause, duration = longest_pause_during(lambda: tiltopt.simulate(set=LONG, trajectory=False))
    assert duration > 0.3, "the call is too short to tell"
    # Held GIL: pause == duration. Released: scheduler slices (ms), a generous quarter here.
    assert pause < duration / 4, (pause, duration)


def test_python_runs_while_sweep_and_check_run():
    pause, duration = longest_pause_during(
        lambda: tiltopt.sweep(set=LONG, params={"gait.rho": [0.0, 0.3]}, jobs=1))
    assert duration > 0.3
    assert pause < duration / 4, (pause, duration)
