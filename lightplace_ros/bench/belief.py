"""Belief benchmarks: update, marginals and hypothetical scoring costs, grid scaling, and the
paper vs exact re-configuration modes (and the residual GP) on one synthetic scenario."""
from __future__ import annotations

import time

import numpy as np

from lightplace_ros.bench import BenchRow, median_time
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


def _scaling_rows(quick: bool) -> list[BenchRow]:
    rows = []
    for size in (13, 25) if quick else (13, 25, 50):
        rng = np.random.default_rng(1)
        world = _world(size)
        b = _loaded(world, FactorGraphParams(), 30, rng)
        cells = iter(_walk(world, rng, 50))
        update = median_time(lambda: (b.add_measurement(next(cells), 100.0), b.mean()), 3, 1)
        marg = _after(lambda: b.add_measurement(next(cells), 100.0), b.std, 3)
        if b._dense():
            memory, how = (2 * b.n) ** 2 * 8, "dense joint covariance"
        else:
            lu = b._cache["lu"]
            memory, how = (lu.L.nnz + lu.U.nnz) * 12, "sparse LU factors (chunked column solves)"
        start = time.perf_counter()
        b.set_configuration(1, rng.uniform(10, 300, b.n))
        recfg = time.perf_counter() - start
        note = f"{b.n} free, {2 * b.n} vars; all std {marg * 1e3:.1f} ms; re-configuration {recfg * 1e3:.0f} ms; {how} {memory / 2**20:.1f} MiB"
        rows.append(BenchRow(f"belief FG scaling {size}x{size}: update (means)", update, None, note))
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
