"""MCAP bags without ROS processes: the committed sample decodes with two independent readers,
rebuilds its recorded beliefs, and damaged bags fail with one clear line."""
import re
from pathlib import Path

import pytest

from bag_helpers import read_with_mcap_ros2, read_with_rosbags
from lightplace_ros.bag.reader import BagError, read_contents, read_messages
from lightplace_ros.bag.rebuild import rebuild
from lightplace_ros.cli import main

SAMPLE = Path(__file__).resolve().parents[1] / "bags" / "level_a_12_steps.mcap"


def test_sample_is_rosbag2_style():
    contents = read_contents(SAMPLE)
    assert contents.complete
    assert contents.types["/belief"] == "lightplace_msgs/msg/BeliefState"
    assert "MSG: std_msgs/Header" in contents.schemas["lightplace_msgs/msg/BeliefState"]
    meta = contents.channel_metadata["/measurement"]
    assert meta["topic_type_hash"].startswith("RIHS01_")
    assert "durability: transient_local" in meta["offered_qos_profiles"]
    assert contents.metadata["lightplace_mission"]["level"] == "A"


def test_independent_readers_agree_on_every_message():
    from rclpy.serialization import deserialize_message
    from lightplace_ros.nodes.recorder_node import message_class
    from bag_helpers import plain
    ours = [(m.topic, plain(deserialize_message(m.data, message_class(m.type_name))))
            for m in read_messages(SAMPLE)]
    rosbags, mcap_ros2 = read_with_rosbags(SAMPLE), read_with_mcap_ros2(SAMPLE)
    assert len(ours) == len(rosbags) == len(mcap_ros2) > 100
    key = lambda item: (item[0], repr(item[1]))  # noqa: E731 - both readers may order ties differently
    assert sorted(rosbags, key=key) == sorted(ours, key=key)
    assert sorted(mcap_ros2, key=key) == sorted(ours, key=key)
    assert {t for t, _ in ours} >= {"/belief", "/measurement", "/light_configuration", "/step_report"}
    assert any(len(m["covariance"]) > 1000 for t, m in ours if t == "/belief/snapshot")


def test_rebuilt_belief_matches_recorded_means():
    result = rebuild(SAMPLE)
    assert result["compared"] == result["recorded"] >= 12
    assert result["max_mean_diff"] <= 1e-9
    assert result["max_std_diff"] <= 1e-9


def test_info_and_rebuild_commands(capsys):
    assert main(["bag-info", str(SAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "steps:     12" in out and "/belief" in out
    assert main(["replay", str(SAMPLE), "--rebuild-belief"]) == 0
    # the sample was recorded on another machine, whose OpenBLAS chose other kernels (AVX2
    # rather than AVX-512): its beliefs match to rounding, not bit for bit (a bag recorded and
    # rebuilt on one machine matches exactly: test_graph_equivalence)
    diffs = re.search(r"max \|mean diff\| (\S+), max \|std diff\| (\S+)$", capsys.readouterr().out)
    assert diffs and max(map(float, diffs.groups())) <= 1e-9


@pytest.mark.parametrize("damage", ["truncated", "garbage", "flipped", "missing"])
def test_damaged_bag_gives_one_clear_line(tmp_path, capsys, damage):
    data = SAMPLE.read_bytes()
    bag = tmp_path / "bad.mcap"
    if damage == "truncated":
        bag.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        bag.write_bytes(b"not a bag at all" * 10)
    elif damage == "flipped":
        bag.write_bytes(data[:5000] + bytes(b ^ 0xFF for b in data[5000:5400]) + data[5400:])
    for command in (["bag-info", str(bag)], ["replay", str(bag), "--rebuild-belief"]):
        assert main(command) == 1
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert str(bag) in err
    with pytest.raises(BagError):
        list(read_messages(bag))


def test_replay_refuses_a_bag_whose_lightplace_messages_have_another_layout(tmp_path):
    """A bag from before a message changed (BeliefState once carried the covariance) would be
    republished misread: replay names the topic and exits 2 before publishing anything."""
    import subprocess
    import sys

    from mcap.writer import Writer

    from lightplace_ros.bag.schema import schema_text

    old = schema_text("lightplace_msgs/msg/BeliefState").replace(
        "float64 measurement_variance", "float64[] covariance\nfloat64 measurement_variance", 1)
    bag = tmp_path / "old.mcap"
    with open(bag, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(name="lightplace_msgs/msg/BeliefState", encoding="ros2msg",
                                        data=old.encode("utf-8"))
        channel = writer.register_channel(topic="/belief", message_encoding="cdr", schema_id=schema)
        writer.add_message(channel_id=channel, log_time=1, publish_time=1, data=b"\x00\x01\x00\x00")
        writer.finish()
    proc = subprocess.run([sys.executable, "-m", "lightplace_ros.cli", "replay", str(bag)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "/belief" in proc.stderr and "Traceback" not in proc.stderr
