"""The committed sample bag (bags/level_a_12_steps.mcap) holds every topic the simulated graph
publishes, with the type it publishes it as: the list comes from recording a 2-step run of the
graph now (``lightplace graph --record``: graph.py's nodes, the recorder's choice of topics),
not from a copy kept by hand. When a node gains a topic, this fails until the sample is
recorded again (docs/bags.md, "The sample bag")."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from lightplace_ros.bag.reader import read_contents

pytestmark = pytest.mark.timeout(300)

SAMPLE = Path(__file__).resolve().parents[1] / "bags" / "level_a_12_steps.mcap"


@pytest.mark.graph       # lightplace graph --record in a subprocess
def test_the_sample_bag_has_every_topic_the_graph_publishes(tmp_path):
    bag = tmp_path / "now.mcap"
    proc = subprocess.run([str(Path(sys.executable).with_name("lightplace")), "graph", "--steps",
                           "2", "--record", str(bag), "--figure", "", "-q"],
                          capture_output=True, text=True, timeout=240, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    now, sample = read_contents(bag).types, read_contents(SAMPLE).types
    assert {"/light_configuration/requested", "/step_report", "/belief"} <= now.keys()
    missing = sorted(now.keys() - sample.keys())
    assert not missing, f"the sample bag lacks {missing}: record it again"
    assert {t: sample[t] for t in now} == now, "a topic's type changed: record the sample again"
