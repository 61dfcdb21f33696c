"""Shared fixtures: the source tree, the built `tiltopt` program, and running it.

CTest sets PYTHONPATH to build/python, TILTOPT_SOURCE_DIR and TILTOPT_BINARY (see
python/CMakeLists.txt); the module under test is the one just built.
"""
import json
import os
import pathlib
import subprocess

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
