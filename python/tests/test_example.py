"""examples/closed_loop.py runs and its loop does what it says: the pointing error, from the
truth in each frame's meta, falls from its offset start."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_closed_loop_example_reduces_the_pointing_error(tmp_path):
    out = tmp_path / "loop.png"
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "closed_loop.py"), "--frames", "8",
                           "--size", "96", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert out.stat().st_size > 0
    line = next(l for l in done.stdout.splitlines() if l.startswith("pointing error"))
    first = float(line.split("first ")[1].split(" px")[0])
    last = float(line.split("last ")[1].split(" px")[0])
    assert last < 0.5 * first, line
