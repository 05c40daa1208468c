"""The graph bench's per-hop breakdown on a hand-made trace (no ROS)."""
import pytest


def test_step_hops_chain_a_synthetic_trace(tmp_path):
    """The bench's breakdown: consecutive events of a step become hops that add up to it."""
    from lightplace_ros.bench.graph import PLAIN_STEP, breakdown, read_trace, step_hops

    lines, t = [], 100.0
    for step in (1, 2):
        for _, node, event, which in PLAIN_STEP[:-1]:
            if event == "ready":
                continue
            t += 0.001 * (len(lines) % 5 + 1)
            lines.append(f"lightplace_{node} {event} {step} {t:.6f}")
            if event == "report received":   # the snapshot came earlier: ready = report
                lines.append(f"lightplace_planner snapshot received {step} {t - 0.0005:.6f}")
    lines.append(f"lightplace_planner goal sent 3 {t + 0.01:.6f}")
    (tmp_path / "trace.txt").write_text("\n".join(lines) + "\n", encoding="ascii")
    events = read_trace(tmp_path / "trace.txt")
    hops = step_hops(events, 1, PLAIN_STEP)
    start = events[("planner", "goal sent", 1)][0]
    assert sum(hops.values()) == pytest.approx(events[("planner", "goal sent", 2)][0] - start)
    assert hops["planner: wait for the snapshot"] == 0.0 and min(hops.values()) >= 0.0
    assert step_hops(events, 3, PLAIN_STEP) is None
    assert set(breakdown(events, 3, PLAIN_STEP, [1, 2])) == set(hops)
