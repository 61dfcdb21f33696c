"""examples/python: the scripts run and reproduce what they claim."""
import os
import subprocess
import sys

from conftest import SOURCE_DIR


def test_fig4_reproduces_the_printed_steady_states(tmp_path):
    out = tmp_path / "fig4.png"
    env = dict(os.environ, MPLBACKEND="Agg")
    result = subprocess.run([sys.executable, str(SOURCE_DIR / "examples" / "python" / "fig4.py"),
                             "--out", str(out)], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "10 of 10 steady states round to the print" in result.stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 20000  # four panels of curves, not an empty canvas
