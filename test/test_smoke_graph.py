"""``lightplace smoke`` end to end: the README's main job until the graph lands."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

LIGHTPLACE = str(Path(sys.executable).parent / "lightplace")  # the venv's console script


@pytest.mark.quick       # the quick tier's end-to-end check of the launcher and two nodes
def test_smoke_command_exchanges_message_and_action(ros_isolation):
    proc = subprocess.run([LIGHTPLACE, "smoke",
                           "--domain-id", str(ros_isolation.domain_id),
                           "--run-dir", str(ros_isolation.run_dir), "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "received Measurement" in proc.stdout
    assert "ApplyConfiguration accepted=True" in proc.stdout
    assert "graph stopped" in proc.stdout
