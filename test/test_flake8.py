"""Code style, as ROS 2 Python packages check it (ament_flake8: line length 99); flake8 is in
the test extra. The configuration is setup.cfg's [flake8] section."""
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    pytest.importorskip("flake8")
    run = subprocess.run([sys.executable, "-m", "flake8", "gib_ros", "test", "launch",
                          "setup.py"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, "flake8 found:\n" + run.stdout + run.stderr
