"""The graph bench's per-hop breakdown on a hand-made trace (no ROS)."""
import pytest


def test_step_hops_chain_a_synthetic_trace(tmp_path):
    """The bench's breakdown: consecutive events of a step become hops that add up to it, and
    the trigger's path beside the chain is measured from the same snapshot."""
    from lightplace_ros.bench.graph import (PLAIN_STEP, REPORT_BESIDE, breakdown, read_trace,
                                            step_hops)

    lines, t = [], 100.0
    for step in (1, 2):
        for _, node, event, which in PLAIN_STEP[:-1]:
            if event == "reported":
                continue
            t += 0.001 * (len(lines) % 5 + 1)
            lines.append(f"lightplace_{node} {event} {step} {t:.6f}")
            if event == "snapshot published":   # the trigger's path, beside the plan
                lines += [f"lightplace_belief belief published {step} {t + 0.0001:.6f}",
                          f"lightplace_placer belief received {step} {t + 0.0002:.6f}",
                          f"lightplace_placer report published {step} {t + 0.0003:.6f}"]
            if event == "plan done":   # the report came during the plan: no wait
                lines.append(f"lightplace_planner report received {step} {t - 0.0005:.6f}")
    lines.append(f"lightplace_planner goal sent 3 {t + 0.01:.6f}")
    (tmp_path / "trace.txt").write_text("\n".join(lines) + "\n", encoding="ascii")
    events = read_trace(tmp_path / "trace.txt")
    hops = step_hops(events, 1, PLAIN_STEP)
    start = events[("planner", "goal sent", 1)][0]
    assert sum(hops.values()) == pytest.approx(events[("planner", "goal sent", 2)][0] - start)
    assert hops["planner: wait for the step report"] == 0.0 and min(hops.values()) >= 0.0
    assert step_hops(events, 3, PLAIN_STEP) is None
    assert set(breakdown(events, 3, PLAIN_STEP, [1, 2])) == set(hops)
    beside = step_hops(events, 1, REPORT_BESIDE)
    assert sum(beside.values()) == pytest.approx(events[("placer", "report published", 1)][0]
                                                 - events[("belief", "snapshot published", 1)][0])


def test_graph_run_overhead_compares_the_steps_with_the_bracketing_in_process_runs():
    """Overhead per step: the graph's steps 2..T (step reports 1 to T) minus the mean of the
    in-process loops before and after, per step; never negative."""
    from lightplace_ros.bench.graph import _GraphRun

    events = {("placer", "report published", 1): [10.0], ("placer", "report published", 5): [10.9]}
    run = _GraphRun({}, events, {"loop": 0.4, "wall": 1.0}, {"loop": 0.6, "wall": 3.0}, ("", ""))
    assert run.overhead(5) == pytest.approx((0.9 - 0.5) / 4)
    assert run.wall == pytest.approx(2.0)
    slow = _GraphRun({}, events, {"loop": 1.2, "wall": 1.0}, {"loop": 1.0, "wall": 1.0}, ("", ""))
    assert slow.overhead(5) == 0.0
