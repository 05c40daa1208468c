"""Smoke-graph node 1: publishes a lightplace_msgs/Measurement and serves ApplyConfiguration.

Proves that custom messages and services work across processes. The measurement is
republished at ``rate_hz`` so a late subscriber still gets one; the service accepts a
configuration whose brightnesses are in [0, 1] and one per position, and echoes it back.
"""
from __future__ import annotations

import sys

from rclpy.node import Node

from lightplace_msgs.msg import Measurement
from lightplace_msgs.srv import ApplyConfiguration
from lightplace_ros.nodes._spin import declare, run_node


class SmokeTalker(Node):
    def __init__(self) -> None:
        super().__init__("smoke_talker")
        self.rate_hz = declare(self, "rate_hz", 10.0, lambda v: v > 0, "> 0")
        self.cell = declare(self, "cell", 84, lambda v: v >= 0, ">= 0")
        self.value = declare(self, "value", 120.0)
        self.step = 0
        self.publisher = self.create_publisher(Measurement, "measurement", 10)
        self.service = self.create_service(ApplyConfiguration, "apply_configuration",
                                           self.on_apply)
        self.create_timer(1.0 / self.rate_hz, self.publish)
        print(f"publishing Measurement on {self.publisher.topic_name} at {self.rate_hz:g} Hz, "
              f"serving {self.service.srv_name}", flush=True)

    def publish(self) -> None:
        self.step += 1
        msg = Measurement(step=self.step, config_id=0, cell=self.cell, value=self.value,
                          variance=1.0)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "map"
        self.publisher.publish(msg)

    def on_apply(self, request: ApplyConfiguration.Request,
                 response: ApplyConfiguration.Response) -> ApplyConfiguration.Response:
        config = request.configuration
        brightness = list(config.brightness)
        if len(brightness) != len(config.positions):
            response.accepted = False
            response.message = (f"{len(config.positions)} positions but {len(brightness)} "
                                f"brightnesses")
        elif not all(0.0 <= b <= 1.0 for b in brightness):
            response.accepted = False
            response.message = "brightness must be in [0, 1]"
        else:
            response.accepted = True
            response.message = f"applied {len(brightness)} lights"
            response.applied = config
        print(f"served ApplyConfiguration config_id={config.config_id}: "
              f"accepted={response.accepted} ({response.message})", flush=True)
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(SmokeTalker, args)


if __name__ == "__main__":
    sys.exit(main())
