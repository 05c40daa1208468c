"""Generators of the docs' generated files (`python -m lightplace_ros.docs_gen` regenerates all).

One module per generated file, each runnable alone (``python -m
lightplace_ros.docs_gen.<module>``, its ``main()``), and each generated file says in its first
line that it is generated and by which command. The reference pages are made from the code, so
they cannot drift (``test/test_reference_docs.py`` regenerates them and fails on a difference):

- ``commands``: ``docs/reference/commands.md``, every ``lightplace`` subcommand's flags (from
  its argparse parser) and behaviour contract (from its module docstring in ``cli/``);
- ``nodes``: ``docs/reference/nodes.md``, every node's parameters (the descriptors the node
  itself declares) and its topics, services and actions (``graph_interfaces``: the running
  graphs' snapshot, ``docs/reference/graph_interfaces.json``).

Nothing here imports rclpy at import time.
"""
