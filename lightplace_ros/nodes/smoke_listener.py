"""Smoke-graph node 2: takes one Measurement, asks for a light configuration, reports, exits.

It places ``n_lights`` lights around the measured cell's neighbourhood (fixed positions:
this is a plumbing test) and sends it as an ApplyConfiguration action goal; it exits 0 once the
result came back accepted, 1 if it was refused or nothing arrived within ``timeout_s``. With
``exit_when_done: false`` it keeps running after the result instead (a long-lived graph for
tests of stopping).
"""
from __future__ import annotations

import sys

from geometry_msgs.msg import Point
from rclpy.action import ActionClient
from rclpy.node import Node

from lightplace_msgs.action import ApplyConfiguration
from lightplace_msgs.msg import LightConfiguration, Measurement
from lightplace_ros.nodes._spin import NodeFinished, declare, run_node


class SmokeListener(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("smoke_listener", **node_options)
        self.n_lights = declare(self, "n_lights", 2, lambda v: 1 <= v <= 16, "in 1..16",
                                description="lights in the configuration it asks for")
        timeout_s = declare(self, "timeout_s", 30.0, lambda v: v > 0, "> 0", description="exit "
                            "1 when no measurement and action result came within this long (s)")
        self.exit_when_done = declare(self, "exit_when_done", True, description="true: exit "
                                      "once the result came; false: keep running after it")
        self.client = ActionClient(self, ApplyConfiguration, "apply_configuration")
        self.subscription = self.create_subscription(Measurement, "measurement",
                                                     self.on_measurement, 10)
        self.pending = None
        self.timeout_timer = self.create_timer(timeout_s, self.on_timeout)

    def on_measurement(self, msg: Measurement) -> None:
        if self.pending is not None or not self.client.server_is_ready():
            return  # one goal at a time; the talker republishes until its server is up
        print(f"received Measurement step={msg.step} cell={msg.cell} value={msg.value:g} "
              f"variance={msg.variance:g}", flush=True)
        config = LightConfiguration(config_id=1, step=msg.step,
                                    positions=[Point(x=0.35 * (i + 1), y=0.7) for i in
                                               range(self.n_lights)],
                                    brightness=[0.5] * self.n_lights)
        config.header.stamp = self.get_clock().now().to_msg()
        self.pending = self.client.send_goal_async(ApplyConfiguration.Goal(configuration=config))
        self.pending.add_done_callback(self.on_goal_response)

    def on_goal_response(self, future) -> None:
        handle = future.result()
        if not handle.accepted:
            print("ApplyConfiguration goal rejected", file=sys.stderr, flush=True)
            raise NodeFinished(1)
        handle.get_result_async().add_done_callback(self.on_result)

    def on_result(self, future) -> None:
        result = future.result().result
        applied = result.applied
        print(f"ApplyConfiguration accepted={result.accepted} message='{result.message}' "
              f"applied config_id={applied.config_id} lights={len(applied.positions)}",
              flush=True)
        self.timeout_timer.cancel()
        if self.exit_when_done or not result.accepted:
            raise NodeFinished(0 if result.accepted else 1)

    def on_timeout(self) -> None:
        print("no measurement and action result within timeout_s", file=sys.stderr,
              flush=True)
        raise NodeFinished(1)


def main(args: list[str] | None = None) -> int:
    return run_node(SmokeListener, args)


if __name__ == "__main__":
    sys.exit(main())
