"""Belief benchmarks: update, marginals and hypothetical scoring costs, grid scaling, and the
paper vs exact re-configuration modes (and the residual GP) on one synthetic scenario."""
from __future__ import annotations

import time

import numpy as np

from lightplace_ros.bench import BenchRow, median_time, peak_rss_bytes
from lightplace_ros.core.belief.factor_graph import FactorGraphBelief, condition_on_measurement
from lightplace_ros.core.belief.params import FactorGraphParams
from lightplace_ros.core.belief.residual_gp import ResidualGPBelief
from lightplace_ros.core.light.world import Box, World


def _world(size: int) -> World:
    side = size * 0.35
    return World(nx=size, ny=size, obstacles=(Box(0.3 * side, 0.6 * side, 0.06 * side, 0.15 * side),
                                              Box(0.7 * side, 0.3 * side, 0.1 * side, 0.05 * side)))


def _field(world: World, sources: np.ndarray, power: np.ndarray) -> np.ndarray:
    """Inverse-square intensity (P = 100, clipped at 0.316 m) at the free cells; no shadows."""
    pts = world.cell_centres[world.free_cells]
    d = np.maximum(np.linalg.norm(pts[:, None] - sources[None], axis=-1), 0.316)
    return (100.0 * power / d ** 2).sum(axis=1)


def _walk(world: World, rng: np.random.Generator, steps: int) -> list[int]:
    cell = int(world.free_cells[0])
    path = []
    for _ in range(steps):
        cell = int(rng.choice(world.move_graph[cell]))
        path.append(cell)
    return path


def _after(setup, fn, repeat: int) -> float:
    """Median time of ``fn()``, each call preceded by an untimed ``setup()``."""
    times = []
    for _ in range(repeat):
        setup()
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2]


def _loaded(world, params, measurements, rng):
    b = FactorGraphBelief(world, params)
    b.set_configuration(0, rng.uniform(10, 300, b.n))
    for cell in _walk(world, rng, measurements):
        b.add_measurement(cell, float(rng.uniform(20, 300)))
    return b


def _timing_rows(quick: bool) -> list[BenchRow]:
    rng = np.random.default_rng(0)
    world = _world(13)
    repeat = 5 if quick else 21
    b = _loaded(world, FactorGraphParams(), 30, rng)
    cells = _walk(world, rng, 200)
    it = iter(cells)
    update = median_time(lambda: (b.add_measurement(next(it), 100.0), b.mean()), repeat)
    marginals = _after(lambda: b.add_measurement(next(it), 100.0), lambda: (b.std(), b.covariance()),
                       repeat)
    cov = b.covariance()
    pos = b.n // 2
    rank1 = median_time(lambda: condition_on_measurement(cov, pos, 1.0), 5 * repeat)
    def gain():
        col = cov[:, pos]
        return 0.5 * np.sum(np.log1p(col * col / (np.diag(cov) * (col[pos] + 1.0) - col * col)))
    score = median_time(gain, 5 * repeat)
    recfg = {}
    for mode in ("paper", "exact"):
        bb = _loaded(world, FactorGraphParams(mode=mode), 30, rng)
        recfg[mode] = median_time(lambda: bb.set_configuration(1, rng.uniform(10, 300, bb.n)), repeat)
    gp = ResidualGPBelief(world)
    gp.set_configuration(0, rng.uniform(10, 300, gp.n))
    for cell in _walk(world, rng, 50):
        gp.add_measurement(cell, 100.0)
    gp_update = median_time(lambda: (gp.add_measurement(next(it), 100.0), gp.mean(), gp.std(),
                                     gp.covariance()), repeat)
    n = f"13x13, {b.n} free cells, {2 * b.n} variables"
    return [
        BenchRow("belief FG: update after one measurement (means, gtsam optimize)", update, 10e-3, n),
        BenchRow("belief FG: all marginals (std of L/parts + covariance of L)", marginals, 20e-3,
                 "from the joint covariance kept by rank-1 updates (update row includes them)"),
        BenchRow("belief: hypothetical measurement, rank-1 covariance update", rank1, 20e-6,
                 f"{b.n}x{b.n} covariance"),
        BenchRow("belief: hypothetical measurement, entropy gain only (O(n))", score, 20e-6,
                 "sum of per-cell 0.5 log(var/var'), no covariance update"),
        BenchRow("belief FG: re-configuration, paper mode", recfg["paper"], None, "30 measurements"),
        BenchRow("belief FG: re-configuration, exact mode", recfg["exact"], None,
                 "30 measurements; eliminates old v_s with gtsam"),
        BenchRow("belief GP: update + all marginals, ~50 measurements", gp_update, None, "13x13"),
    ]


#: grid sides of the belief's scaling rows (full bench; quick: the first two)
SCALING_SIZES = (13, 25, 40, 57, 80, 100)


def scaling_row(size: int, mode: str = "paper", configs: int = 3, per_config: int = 30,
                seed: int = 1, depth: int = 15) -> dict:
    """The factor-graph belief's costs on a ``size`` x ``size`` grid (``_world``: two boxes),
    measured in this process with params/belief.yaml's limits (dense up to ``dense_limit``
    variables, the sparse posterior beyond): ``configs`` configurations of ``per_config``
    measurements along a random walk. Per measurement, ``step``: the update and every marginal
    (means, stds of L, L^u and L^s, the covariance diagonal, the trigger's log-likelihood);
    ``rows``: the planner's covariance rows within ``depth`` moves; ``reconfiguration``: each
    configuration after the first. Seconds of wall time, and the same as this process's CPU
    time (``*_cpu``: what a loaded machine's wall time hides); ``peak_bytes``: this process's
    VmHWM at the end. ``mode`` "gp": the residual-GP baseline instead.
    What ``bench.scaling`` or a child process (``python -m lightplace_ros.bench.belief SIZE``)
    calls."""
    from dataclasses import replace as _replace

    from lightplace_ros.core.belief.params import load_belief_params
    from lightplace_ros.core.decision.planner import reachable_positions
    from lightplace_ros.core.params import params_file

    rng = np.random.default_rng(seed)
    world = _world(size)
    graph_params, gp_params = load_belief_params(params_file("belief.yaml"))
    clock = time.perf_counter, time.process_time
    start = [c() for c in clock]
    b = (ResidualGPBelief(world, gp_params) if mode == "gp"
         else FactorGraphBelief(world, _replace(graph_params, mode=mode)))
    setup = [c() - s for c, s in zip(clock, start)]
    desired = rng.uniform(10, 300, b.n)
    walk = iter(_walk(world, rng, configs * per_config))
    steps, rows, recfg, n_rows = [], [], [], []
    for config in range(configs):
        pred = rng.uniform(10, 300, b.n)
        start = [c() for c in clock]
        b.set_configuration(config, pred)
        if config:
            recfg.append([c() - s for c, s in zip(clock, start)])
        for _ in range(per_config):
            cell = next(walk)
            start = [c() for c in clock]
            b.add_measurement(cell, float(rng.uniform(20, 300)))
            b.mean(), b.std(), b.std_unknown(), b.std_configured(), b.covariance_diagonal()
            b.log_likelihood(desired)
            steps.append([c() - s for c, s in zip(clock, start)])
            reach = reachable_positions(world, cell, depth)
            start = [c() for c in clock]
            b.covariance_rows(reach)
            rows.append([c() - s for c, s in zip(clock, start)])
            n_rows.append(reach.size)
    path = "gp" if mode == "gp" else "dense" if b._dense() else "sparse"
    out = {"size": size, "mode": mode, "free": int(b.n), "path": path, "rows_count": int(np.median(n_rows)),
           "peak_bytes": peak_rss_bytes()}
    for k, suffix in enumerate(("", "_cpu")):
        out["setup" + suffix] = setup[k]
        for name, values in (("step", steps), ("rows", rows), ("reconfiguration", recfg)):
            v = np.array([t[k] for t in values]) if values else np.array([np.nan])
            out[f"{name}_median{suffix}"] = float(np.median(v))
            out[f"{name}_p95{suffix}"] = float(np.percentile(v, 95))
    return out


def scaling_row_in_child(size: int, mode: str = "paper", timeout: float = 900.0) -> dict | None:
    """``scaling_row`` in a process of its own (so the peak is that size's own), or None if it
    failed or took longer than ``timeout`` seconds."""
    import json
    import subprocess
    import sys
    try:
        done = subprocess.run([sys.executable, "-m", "lightplace_ros.bench.belief", str(size), mode],
                              capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return None
    if done.returncode != 0:
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def _scaling_rows(quick: bool) -> list[BenchRow]:
    rows = []
    for size in SCALING_SIZES[:2] if quick else SCALING_SIZES:
        r = scaling_row_in_child(size)
        if r is None:
            rows.append(BenchRow(f"belief FG scaling {size}x{size}: failed or timed out", float("nan")))
            continue
        note = (f"{r['free']} free, {r['path']} path; p95 {r['step_p95'] * 1e3:.0f} ms (CPU: median "
                f"{r['step_median_cpu'] * 1e3:.0f} ms); covariance rows ({r['rows_count']}) "
                f"{r['rows_median'] * 1e3:.0f} ms; re-configuration {r['reconfiguration_median'] * 1e3:.0f}"
                f" ms; peak {r['peak_bytes'] / 2**20:.0f} MiB")
        rows.append(BenchRow(f"belief FG scaling {size}x{size}: update + every marginal", r["step_median"],
                             None, note))
    return rows


def compare_modes(seed: int = 0, configs: int = 4, per_config: int = 15) -> dict[str, dict[str, float]]:
    """Paper vs exact vs residual GP on one synthetic scenario (13x13, two boxes).

    Truth: configured light 1.15 x the inverse-square prediction (missed reflections) plus an
    unknown field from 5 lights at brightness 0.1; sensor noise std 1. Reported at the end:
    RMSE of mean(L) over free cells, mean std of L, and the fraction of cells within 2 std.
    """
    rng = np.random.default_rng(seed)
    world = _world(13)
    x1, y1 = world.width, world.height
    unknown = _field(world, rng.uniform((0, 0), (x1, y1), (5, 2)), np.full(5, 0.1))
    beliefs = {"paper": FactorGraphBelief(world, FactorGraphParams(mode="paper")),
               "exact": FactorGraphBelief(world, FactorGraphParams(mode="exact")),
               "residual GP": ResidualGPBelief(world)}
    seconds = dict.fromkeys(beliefs, 0.0)

    def timed(name, fn, *args):
        start = time.perf_counter()
        fn(*args)
        seconds[name] += time.perf_counter() - start

    path = iter(_walk(world, rng, configs * per_config))
    for cid in range(configs):
        pred = _field(world, rng.uniform((0, 0), (x1, y1), (4, 2)), rng.uniform(0.2, 1.0, 4))
        truth = 1.15 * pred + unknown
        for name, b in beliefs.items():
            timed(name, b.set_configuration, cid, pred)
        for _ in range(per_config):
            cell = next(path)
            y = max(float(truth[world.free_index[cell]] + rng.normal(0, 1.0)), 0.0)
            for name, b in beliefs.items():
                timed(name, lambda: (b.add_measurement(cell, y), b.mean(), b.std()))
    out = {}
    for name, b in beliefs.items():
        err = b.mean() - truth
        out[name] = {"rmse": float(np.sqrt(np.mean(err ** 2))), "mean_std": float(b.std().mean()),
                     "within_2std": float(np.mean(np.abs(err) < 2 * b.std())),
                     "seconds": seconds[name]}
    return out


def rows(quick: bool) -> list[BenchRow]:
    out = _timing_rows(quick) + _scaling_rows(quick)
    seeds = range(2 if quick else 5)
    results = [compare_modes(seed) for seed in seeds]
    for name in results[0]:
        avg = {k: np.mean([r[name][k] for r in results]) for k in results[0][name]}
        # the time of one whole run (4 configurations, 60 updates with means and stds)
        out.append(BenchRow(f"belief accuracy, {name} (4 configs x 15 meas.)", avg["seconds"], None,
                            f"RMSE {avg['rmse']:.1f}, mean std {avg['mean_std']:.1f}, "
                            f"{100 * avg['within_2std']:.0f}% within 2 std, {len(results)} seeds"))
    return out


if __name__ == "__main__":
    import json
    import sys
    print(json.dumps(scaling_row(int(sys.argv[1]), *(sys.argv[2:3] or ["paper"]))))
