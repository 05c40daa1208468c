"""The node-graph figures ``docs/images/node_graph.svg`` (sim) and ``field_graph.svg``.

Drawn from ``docs/reference/graph_interfaces.json`` (what running graphs had; see
``graph_interfaces.py``) as a bus diagram read left to right along a step's data: one box per
node, in ``FLOW`` order (the sensor, the belief, the planner, the placer), a lifeline down from
each, and one lane per topic, action or service that links nodes of the graph: a dot where a
node publishes (or is the client), an arrowhead where it subscribes (or serves). What no node
of the graph reads (viewers', bags' and tools' interfaces) is listed under its node; a node
that subscribes to every topic (the recorder) gets a note instead of a mark on every lane.
Deterministic SVG (fixed hash salt, no date). Run
``python -m lightplace_ros.docs_gen.node_graph_figure``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lightplace_ros.docs_gen.graph_interfaces import COMMAND as INTERFACES_COMMAND
from lightplace_ros.docs_gen.graph_interfaces import OUTPUT as INTERFACES, ROOT, load

OUTPUTS = {"sim": ROOT / "docs" / "images" / "node_graph.svg",
           "field": ROOT / "docs" / "images" / "field_graph.svg"}
COMMAND = "python -m lightplace_ros.docs_gen.node_graph_figure"
#: the columns, left to right: where a step's data comes from to where it goes (nodes not
#: named here follow, sorted)
FLOW = ("kobuki", "turtlebot_bridge", "sim", "simulated_lux", "serial_lux", "light_sensor",
        "belief", "planner", "placer", "operator", "field_survey", "mission_monitor", "recorder")
#: lane kind -> (the kinds that send, the kinds that receive, colour, line style)
LANES = {"topic": ("publishers", "subscriptions", "#1f5fa8", "-"),
         "action": ("action_clients", "action_servers", "#d2691e", "--"),
         "service": ("clients", "services", "#2e8b57", ":")}
TITLES = {"sim": "Sim graph (lightplace graph)",
          "field": "Field graph (lightplace field; rehearsal stand-ins dashed)"}
COLUMN_IN, LABELS_IN, LANE_IN = 1.55, 3.0, 0.27
#: what a node does that no ROS interface shows (listed under it)
NOTES = {"simulated_lux": ["(writes its readings to the", "pseudo-terminal serial_lux", "reads)"]}


@dataclass
class Lane:
    """One topic, action or service and who sends and receives it."""
    name: str
    kind: str
    type: str
    senders: list[str] = field(default_factory=list)
    receivers: list[str] = field(default_factory=list)


def _recorders(graph: dict) -> set[str]:
    """Nodes that subscribe to every topic another node publishes (and publish none)."""
    published = {t for kinds in graph.values() for t in kinds["publishers"]}
    return {name for name, kinds in graph.items() if len(published) > 3 and not kinds["publishers"]
            and published - set(graph[name]["publishers"]) <= set(kinds["subscriptions"])}


def columns(graph: dict) -> list[str]:
    """The graph's nodes, left to right."""
    known = [name for name in FLOW if name in graph]
    return known + sorted(set(graph) - set(known))


def lanes(graph: dict) -> tuple[list[Lane], dict[str, list[str]]]:
    """The lanes linking nodes (in column order of their first sender), and per node what it
    has that no other node of the graph uses ("/topic" lines, "serves /x" ...)."""
    order = columns(graph)
    skip = _recorders(graph)
    found: dict[tuple[str, str], Lane] = {}
    for name in order:
        for kind, (send, receive, _, _) in LANES.items():
            for role, side in ((send, "senders"), (receive, "receivers")):
                if name in skip and role == "subscriptions":
                    continue
                for topic, types in graph[name][role].items():
                    lane = found.setdefault((kind, topic), Lane(topic, kind, ", ".join(types)))
                    getattr(lane, side).append(name)
    linked = [lane for lane in found.values() if lane.senders and lane.receivers]
    linked.sort(key=lambda lane: (list(LANES).index(lane.kind), order.index(lane.senders[0]),
                                  lane.name))
    alone: dict[str, list[str]] = {name: [] for name in order}
    verbs = {("topic", "senders"): "", ("topic", "receivers"): "reads ",
             ("action", "senders"): "calls ", ("action", "receivers"): "serves ",
             ("service", "senders"): "calls ", ("service", "receivers"): "serves "}
    for lane in sorted(found.values(), key=lambda lane: lane.name):
        if lane.senders and lane.receivers:
            continue
        side = "senders" if lane.senders else "receivers"
        for name in getattr(lane, side):
            alone[name].append(verbs[lane.kind, side] + lane.name)
    return linked, alone


def _shared(alone: dict[str, list[str]]) -> list[str]:
    """Unlinked lines that more than two nodes have (``/diagnostics``): one footnote each."""
    counts: dict[str, int] = {}
    for lines in alone.values():
        for line in lines:
            counts[line] = counts.get(line, 0) + 1
    return sorted(line for line, n in counts.items() if n > 2)


def draw(graph: dict, title: str, rehearsal_only=()):
    """The figure of one graph (node -> kind -> {name: [types]})."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import FancyBboxPatch

    order = columns(graph)
    linked, alone = lanes(graph)
    shared = _shared(alone)
    alone = {name: [line for line in lines if line not in shared] for name, lines in alone.items()}
    recorders = _recorders(graph)
    unlinked_rows = max([len(lines) + len(NOTES.get(name, [])) for name, lines in alone.items()]
                        + [0])
    width = LABELS_IN + COLUMN_IN * len(order) + 0.6
    lanes_top = 1.35
    lanes_bottom = lanes_top + LANE_IN * (len(linked) - 1)
    list_top = lanes_bottom + 0.45
    height = list_top + 0.16 * (unlinked_rows + 1) + 0.2 * len(shared) + 0.45
    fig = plt.figure(figsize=(width, height))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)      # y grows downwards, in inches
    ax.axis("off")
    x_of = {name: LABELS_IN + COLUMN_IN * (i + 0.5) for i, name in enumerate(order)}
    ax.text(0.15, 0.3, title, fontsize=12, fontweight="bold", va="center")
    ax.text(0.15, 0.55, f"drawn by `{COMMAND}` from {INTERFACES.relative_to(ROOT)} "
                        f"(`{INTERFACES_COMMAND}`)", fontsize=7, color="0.4", va="center")
    for name in order:
        x = x_of[name]
        stand_in = name in rehearsal_only
        ax.add_patch(FancyBboxPatch((x - 0.62, 0.7), 1.24, 0.42, boxstyle="round,pad=0.02",
                                    facecolor="#fff4d6" if stand_in else "#e8eef8",
                                    edgecolor="0.25", linestyle="--" if stand_in else "-"))
        ax.text(x, 0.86 if stand_in or name in recorders else 0.91, name, ha="center",
                va="center", fontsize=9, fontweight="bold")
        note = "rehearsal stand-in" if stand_in else "records every topic" \
            if name in recorders else ""
        if note:
            ax.text(x, 1.02, note, ha="center", va="center", fontsize=6.5, style="italic")
        ax.plot([x, x], [1.14, lanes_bottom + 0.12], color="0.8", lw=0.8, zorder=0)
    for row, lane in enumerate(linked):
        y = lanes_top + LANE_IN * row
        _, _, colour, style = LANES[lane.kind]
        xs = [x_of[name] for name in lane.senders + lane.receivers]
        ax.plot([min(xs), max(xs)], [y, y], color=colour, lw=1.6, linestyle=style, zorder=1)
        ax.text(LABELS_IN - 0.12, y, lane.name, ha="right", va="center", fontsize=8,
                color=colour, family="monospace")
        ax.text(max(xs) + 0.12, y - 0.07, lane.type.split("/")[-1], ha="left", va="center",
                fontsize=6, color="0.45")
        for name in lane.senders:
            ax.plot(x_of[name], y, marker="o", markersize=7, color=colour, zorder=3)
        for name in lane.receivers:
            ax.plot(x_of[name], y, marker="^", markersize=8, color=colour, zorder=3,
                    markeredgecolor="white", markeredgewidth=0.6)
    if unlinked_rows:
        ax.text(LABELS_IN - 0.12, list_top, "used by no other node\n(viewers, bags, tools)",
                ha="right", va="top", fontsize=7, color="0.35")
    for name, lines in alone.items():
        lines = lines + NOTES.get(name, [])
        for i, line in enumerate(lines):
            ax.text(x_of[name], list_top + 0.16 * i, line, ha="center", va="top", fontsize=6,
                    color="0.3", family="monospace")
    y = list_top + 0.16 * (unlinked_rows + 1) + 0.1
    for line in shared:
        users = [name for name, kinds in graph.items()
                 if line.split()[-1] in {t for role in kinds.values() for t in role}
                 and name not in recorders]
        ax.text(0.15, y, f"{line} (for viewers): published by {', '.join(users)}",
                fontsize=7, color="0.3", family="monospace", va="center")
        y += 0.2
    handles = [Line2D([], [], color=colour, linestyle=style, lw=1.6, label=kind)
               for kind, (_, _, colour, style) in LANES.items()]
    handles += [Line2D([], [], color="0.3", marker="o", linestyle="", label="publishes / calls"),
                Line2D([], [], color="0.3", marker="^", linestyle="",
                       label="subscribes / serves")]
    ax.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.15 / width, 0.05 / height),
              ncol=len(handles), fontsize=7, frameon=False)
    return fig


def save(fig, path: Path) -> None:
    """``fig`` as a byte-stable SVG with its text kept as text (searchable, testable), its
    second line saying it is generated."""
    import io

    import matplotlib
    import matplotlib.pyplot as plt
    buffer = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": "lightplace", "svg.fonttype": "none"}):
        fig.savefig(buffer, format="svg", metadata={"Date": None})
    plt.close(fig)
    declaration, _, rest = buffer.getvalue().partition("\n")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"{declaration}\n<!-- generated by `{COMMAND}`: do not edit -->\n{rest}",
                    encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    data = load()
    for graph, path in OUTPUTS.items():
        save(draw(data[graph], TITLES[graph], data.get("rehearsal_only", ())), path)
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
