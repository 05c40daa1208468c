"""The guard that lets the mission nodes run on rclpy's events executor: an exception raised
in a Future's done-callback (ResentGoal's) must reach the spinning code, not kill the process."""
import subprocess
import sys

SCRIPT = r'''
import rclpy
from rclpy.node import Node
from rclpy.task import Future
from lightplace_ros.nodes._goals import ResentGoal
from lightplace_ros.nodes._spin import NodeFinished, events_executor

rclpy.init()
executor = events_executor()
node = Node("guard_test")
executor.add_node(node)
guard = ResentGoal.__new__(ResentGoal)
guard._node = node
future = Future(executor=executor)
def finish(_future):
    raise NodeFinished(7)
future.add_done_callback(guard._guarded(finish))
node.create_timer(0.01, lambda: future.done() or future.set_result(1))
try:
    for _ in range(50):
        executor.spin_once(timeout_sec=0.1)
    code = 1
except NodeFinished as finished:
    code = finished.code
executor.shutdown(timeout_sec=1.0)
node.destroy_node()
rclpy.try_shutdown()
raise SystemExit(code)
'''


def test_exception_in_a_done_callback_reaches_the_spinner(ros_isolation):
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 7, proc.stderr
