"""The QoS profiles of the graph's topics, in one place so publishers and subscribers match.

- LATCHED: state a late joiner needs only the latest of (transient local, depth 1).
- HISTORY: a whole mission's events (configurations, measurements, poses, step reports),
  transient local with room for every step, so a restarted node receives them all again.
- BELIEF: the latest few beliefs and planner snapshots (transient local); a snapshot is large
  (covariance rows of L).
- ANNOUNCEMENT: news only a running node can use early (volatile, depth 1): a node that
  misses it loses time, not data, e.g. the placer's configuration before it is applied.
- READINGS: a sensor's stream (``light_sensor/raw``; volatile): room for a second of readings
  at a few hundred a second, so a reader busy for a moment (beside a belief update on two
  cores) misses none of a stop's consecutive readings; with depth 10 a rehearsal's 500
  readings a second lost some, and a stop's median then depended on which.
- DIAGNOSTICS: for readers of ``/diagnostics``, where every node publishes (LATCHED): one
  topic, one history, so a depth-1 reader keeps only whichever node published last and loses
  the others' statuses.
"""
from rclpy.qos import DurabilityPolicy, QoSProfile

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
HISTORY = QoSProfile(depth=10000, durability=DurabilityPolicy.TRANSIENT_LOCAL)
BELIEF = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
ANNOUNCEMENT = QoSProfile(depth=1, durability=DurabilityPolicy.VOLATILE)
DIAGNOSTICS = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
READINGS = QoSProfile(depth=500, durability=DurabilityPolicy.VOLATILE)
