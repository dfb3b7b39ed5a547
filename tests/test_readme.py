"""The README's Python example runs as written (from the repository's root, as a user would) and prints
the run's status, a metric and the verdict."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_the_readme_python_example_runs():
    text = (ROOT / "README.md").read_text()
    code = re.search(r"## Using it from Python\n\n```python\n(.*?)```", text, re.S).group(1)
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    status, ef, verdict = done.stdout.strip().splitlines()[-1].split(" ", 2)
    assert status == "complete" and 0 < float(ef) < 1.5 and verdict == "no bounds"
