"""The live Foxglove view as one more node of a graph (``lightplace graph --foxglove [PORT]``,
the field launch's option): the spec of ``nodes/foxglove_bridge_node.py`` for the launcher, and
its shipped layouts (``foxglove/lightplace.json``, ``rviz/lightplace.rviz``)."""
from __future__ import annotations

from lightplace_ros.launcher import NodeSpec

NAME = "foxglove_bridge"
MODULE = "lightplace_ros.nodes.foxglove_bridge_node"
DEFAULT_PORT = 8765


def foxglove_spec(port: int = DEFAULT_PORT, host: str = "127.0.0.1") -> NodeSpec:
    """The bridge node serving every topic of the graph on ``host``:``port`` (a port taken
    fails the graph at its start, with the node's one line)."""
    return NodeSpec(name=NAME, module=MODULE, parameters={"host": host, "port": int(port)})
