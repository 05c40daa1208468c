"""``python -m lightplace_ros.docs_gen``: regenerate every generated doc file, in dependency
order (the interface snapshot first: the figures, the policies and the nodes page read it)."""
from __future__ import annotations

import sys

from lightplace_ros.docs_gen import (commands, field_files, graph_interfaces, launch_arguments,
                                     node_graph_figure, nodes, sros2_policy)

#: each generator's main(), the snapshot of the running graphs first
GENERATORS = (graph_interfaces, node_graph_figure, sros2_policy, commands, nodes, field_files,
              launch_arguments)


def main() -> int:
    for generator in GENERATORS:
        code = generator.main([])
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
