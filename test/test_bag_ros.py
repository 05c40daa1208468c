"""The recorder node against live publishers (own ROS domain per test): what was published is
what two independent readers decode; a SIGKILLed recorder leaves a bag readable up to its last
flushed chunk."""
import signal
import time

import pytest

from bag_helpers import plain, read_with_mcap_ros2, read_with_rosbags
from lightplace_ros.bag.reader import BagError, read_messages
from lightplace_ros.cli import main
from lightplace_ros.launcher import Launcher, NodeSpec

pytestmark = pytest.mark.timeout(60)


def _wait(condition, timeout, spin=None):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "condition not met in time"
        spin() if spin else None
        time.sleep(0.02)


@pytest.fixture
def node(ros_isolation):
    import rclpy
    rclpy.init()
    n = rclpy.create_node("bag_test_publisher")
    yield n
    n.destroy_node()
    rclpy.try_shutdown()


def _messages(i):
    from lightplace_msgs.msg import BeliefState, LightConfiguration, Measurement
    from geometry_msgs.msg import Point
    from sensor_msgs.msg import Illuminance
    return {
        "/belief": BeliefState(step=i, config_id=1, free_cells=[1, 5, 9], mean=[0.5 * i, 1.0, 2.0],
                               std=[0.1] * 3, std_unknown=[float(k) / 7 for k in range(3)],
                               measurement_variance=0.25, log_likelihood_desired=-3.5 * i),
        "/measurement": Measurement(step=i, config_id=1, cell=7, value=1.25 + i, variance=0.5),
        "/light_configuration": LightConfiguration(config_id=i, step=i, brightness=[0.3, 1.0],
                                                   positions=[Point(x=1.0, y=2.0), Point(x=-0.5)]),
        "/light_sensor/raw": Illuminance(illuminance=10.0 * i, variance=0.01),
    }


def _recorder(ros_isolation, bag, **params):
    return Launcher([NodeSpec(name="recorder", module="lightplace_ros.nodes.recorder_node",
                              parameters={"output": str(bag), **params})],
                    run_dir=ros_isolation.run_dir, domain_id=ros_isolation.domain_id)


def _publishers(node):
    from rclpy.qos import DurabilityPolicy, QoSProfile
    qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return {t: node.create_publisher(type(m), t, qos) for t, m in _messages(0).items()}


def test_recorded_messages_decode_as_published(ros_isolation, node, tmp_path):
    import rclpy
    bag = tmp_path / "run.mcap"
    pubs = _publishers(node)
    published = {t: [] for t in pubs}
    with _recorder(ros_isolation, bag, topics=list(pubs)) as run:
        _wait(lambda: all(p.get_subscription_count() for p in pubs.values()), 30,
              lambda: rclpy.spin_once(node, timeout_sec=0.05))
        for i in range(5):
            for topic, msg in _messages(i).items():
                pubs[topic].publish(msg)
                published[topic].append(plain(msg))
        # the recorder flushes a chunk once a second: wait until all 20 are on disk
        _wait(lambda: bag.exists() and len(list(read_messages(bag, allow_truncated=True))) == 20, 30)
    assert run.result.returncodes["recorder"] == 0
    for reader in (read_with_rosbags, read_with_mcap_ros2):
        decoded = {t: [] for t in pubs}
        for topic, fields in reader(bag):
            decoded[topic].append(fields)
        assert decoded == published, reader.__name__


def test_sigkilled_recorder_leaves_readable_bag(ros_isolation, node, tmp_path, capsys):
    bag = tmp_path / "killed.mcap"
    pubs = _publishers(node)
    with _recorder(ros_isolation, bag, topics=["/measurement"], flush_period=0.2) as run:
        import rclpy
        _wait(lambda: pubs["/measurement"].get_subscription_count(), 30,
              lambda: rclpy.spin_once(node, timeout_sec=0.05))
        for i in range(10):
            pubs["/measurement"].publish(_messages(i)["/measurement"])
        _wait(lambda: bag.exists() and len(list(read_messages(bag, allow_truncated=True))) == 10, 30)
        run.signal("recorder", signal.SIGKILL)
        _wait(lambda: not run.running()["recorder"], 10)
    steps = [m.topic for m in read_messages(bag, allow_truncated=True)]
    assert len(steps) == 10
    with pytest.raises(BagError, match="truncated"):
        list(read_messages(bag))
    assert main(["bag-info", str(bag)]) == 1
    assert "truncated" in capsys.readouterr().err
    assert main(["bag-info", str(bag), "--allow-truncated"]) == 0


def test_a_restarted_recorder_keeps_its_first_bag_and_writes_the_next_name(ros_isolation, node,
                                                                          tmp_path, capsys):
    """SIGKILLed and respawned on the same ``output`` (the field graph's restart), the recorder
    leaves the first bag as it was on disk and records again into ``<name>.1.mcap``: the
    history again, then what follows; a third start writes ``<name>.2.mcap``."""
    import rclpy
    bag = tmp_path / "bag_3.mcap"
    pubs = _publishers(node)
    spec = NodeSpec(name="recorder", module="lightplace_ros.nodes.recorder_node", respawn=True,
                    parameters={"output": str(bag), "topics": ["/measurement"],
                                "flush_period": 0.2})
    second = tmp_path / "bag_3.1.mcap"

    def recorded(path):
        return [m.data for m in read_messages(path, allow_truncated=True)] if path.exists() else []

    with Launcher([spec], run_dir=ros_isolation.run_dir, domain_id=ros_isolation.domain_id) as run:
        _wait(lambda: pubs["/measurement"].get_subscription_count(), 30,
              lambda: rclpy.spin_once(node, timeout_sec=0.05))
        for i in range(5):
            pubs["/measurement"].publish(_messages(i)["/measurement"])
        _wait(lambda: len(recorded(bag)) == 5, 30)
        first = bag.read_bytes()
        run.signal("recorder", signal.SIGKILL)
        _wait(lambda: len(recorded(second)) == 5, 30, run.poll)    # the history, again
        for i in range(5, 8):
            pubs["/measurement"].publish(_messages(i)["/measurement"])
        _wait(lambda: len(recorded(second)) == 8, 30, run.poll)
    assert bag.read_bytes() == first
    assert recorded(second)[:5] == recorded(bag)
    assert "[launcher] 'recorder' exited with -9 (SIGKILL); restarted (1 of 3)" in \
        (ros_isolation.run_dir / "recorder.err").read_text()
    assert f"writing {second}" in (ros_isolation.run_dir / "recorder.err").read_text()
    capsys.readouterr()
    assert main(["bag-info", str(bag)]) == 1
    err = capsys.readouterr().err.strip()
    assert "truncated after 5 messages" in err and "\n" not in err     # one line
    assert main(["bag-info", str(bag), "--allow-truncated"]) == 0
    with _recorder(ros_isolation, bag, topics=["/measurement"]) as again:
        _wait(lambda: (tmp_path / "bag_3.2.mcap").exists(), 30)
        again.stop()
    assert bag.read_bytes() == first and len(recorded(second)) == 8
