"""Smoke-graph node 1: publishes a lightplace_msgs/Measurement and serves ApplyConfiguration.

Proves that custom messages and actions work across processes. The measurement is
republished at ``rate_hz`` so a late subscriber still gets one; the action server accepts a
configuration whose brightnesses are in [0, 1] and one per position, and echoes it back as
the result (anything else is aborted with the reason).
"""
from __future__ import annotations

import sys

from rclpy.action import ActionServer
from rclpy.node import Node

from lightplace_msgs.action import ApplyConfiguration
from lightplace_msgs.msg import Measurement
from lightplace_ros.nodes._spin import declare, run_node


class SmokeTalker(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("smoke_talker", **node_options)
        self.rate_hz = declare(self, "rate_hz", 10.0, lambda v: v > 0, "> 0",
                               description="measurements published per second (Hz)")
        self.cell = declare(self, "cell", 84, lambda v: v >= 0, ">= 0",
                            description="cell index of the published measurement")
        self.value = declare(self, "value", 120.0,
                             description="value of the published measurement (sensor units)")
        self.step = 0
        self.publisher = self.create_publisher(Measurement, "measurement", 10)
        self.action = ActionServer(self, ApplyConfiguration, "apply_configuration", self.on_apply)
        self.create_timer(1.0 / self.rate_hz, self.publish)
        print(f"publishing Measurement on {self.publisher.topic_name} at {self.rate_hz:g} Hz, "
              f"serving action {self.resolve_topic_name('apply_configuration')}", flush=True)

    def publish(self) -> None:
        self.step += 1
        msg = Measurement(step=self.step, config_id=0, cell=self.cell, value=self.value,
                          variance=1.0)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "map"
        self.publisher.publish(msg)

    def on_apply(self, goal_handle) -> ApplyConfiguration.Result:
        config = goal_handle.request.configuration
        brightness = list(config.brightness)
        result = ApplyConfiguration.Result()
        if len(brightness) != len(config.positions):
            result.message = (f"{len(config.positions)} positions but {len(brightness)} "
                              f"brightnesses")
        elif not all(0.0 <= b <= 1.0 for b in brightness):
            result.message = "brightness must be in [0, 1]"
        else:
            result.accepted = True
            result.message = f"applied {len(brightness)} lights"
            result.applied = config
        print(f"served ApplyConfiguration config_id={config.config_id}: "
              f"accepted={result.accepted} ({result.message})", flush=True)
        if result.accepted:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result


def main(args: list[str] | None = None) -> int:
    return run_node(SmokeTalker, args)


if __name__ == "__main__":
    sys.exit(main())
