"""Two threads simulating at once are faster than one after the other (the GIL is released).

Timing-dependent (labelled `timing` in CTest): it needs two cores that are not busy with
something else. It asks for a generous margin (concurrent at most 0.8 of sequential, where
two free cores give ~0.5) and takes the best of three attempts; with fewer than two CPUs it
is skipped.
"""
import os
import threading
import time

import pytest

import tiltopt

LONG = ["sim.duration=1000", "sim.settle_time=0"]


def run():
    tiltopt.simulate(set=LONG, trajectory=False)


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs")
def test_two_threads_are_faster_than_one_after_the_other():
    ratios = []
    for _ in range(3):
        start = time.perf_counter()
        run()
        run()
        sequential = time.perf_counter() - start
        threads = [threading.Thread(target=run) for _ in range(2)]
        start = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        concurrent = time.perf_counter() - start
        ratios.append(concurrent / sequential)
        if ratios[-1] < 0.8:
            break
    assert min(ratios) < 0.8, ratios
