"""Shared fixtures: the source tree, the built `tiltopt` program, and running it.

CTest sets PYTHONPATH to build/python, TILTOPT_SOURCE_DIR and TILTOPT_BINARY (see
python/CMakeLists.txt); the module under test is the one just built.
"""
import json
import os
import pathlib
import signal
import subprocess
import threading
import time

import pytest

SOURCE_DIR = pathlib.Path(os.environ.get("TILTOPT_SOURCE_DIR", pathlib.Path(__file__).parents[2]))
BINARY = os.environ.get("TILTOPT_BINARY", str(SOURCE_DIR / "build" / "tiltopt"))
PAPER = SOURCE_DIR / "configs" / "paper"


def run_cli(*args, check=True):
    """Runs the tiltopt program; returns the CompletedProcess (text mode)."""
    result = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True)
    if check and result.returncode not in (0, 1):
        raise AssertionError(f"tiltopt {args} exited {result.returncode}: {result.stderr}")
    return result


def cli_error(*args):
    """The message the program prints for bad input (exit 2), without its prefix."""
    result = run_cli(*args, check=False)
    assert result.returncode == 2, (args, result.returncode, result.stderr)
    line = result.stderr.strip().splitlines()[0]
    prefix = "tiltopt: error: "
    assert line.startswith(prefix), line
    return line[len(prefix):]


def read_json(path):
    with open(path) as f:
        return json.load(f)


@pytest.fixture
def paper():
    return PAPER


def interrupt_from_a_python_thread(call, iterations=200):
    """Runs call() on this (the main) thread while a second Python thread, once the call has
    been entered, runs `iterations` loop turns (each gives the GIL up for 1 ms) and then sends
    SIGINT to this process. Returns the KeyboardInterrupt the call raised.

    No clock is read: the call is made long (tens of seconds uninterrupted) and the second
    thread's turns need the GIL. With the GIL released during the call, the thread finishes
    its turns and the signal stops the call; with the GIL held, the thread is stuck until
    the call has ended by itself, and no KeyboardInterrupt comes out of it (test fails).
    """
    entered = threading.Event()

    def interrupter():
        entered.wait()
        for _ in range(iterations):
            time.sleep(0.001)
        os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=interrupter)
    thread.start()
    try:
        with pytest.raises(KeyboardInterrupt) as caught:
            entered.set()
            call()
    finally:
        thread.join()
    return caught.value
