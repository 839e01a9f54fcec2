"""Benchmark of the look-up-table depth lookup (thesis Sec. 3.12): time per lookup of one
match and per match in a batch of 1000, on a table of 13 x 13 circles and on one of
51 x 51 (16x the circles). O(1) lookups (the cell rasters) make the two times equal:
``lut_lookup_dense_over_sparse`` near 1."""

from __future__ import annotations

import time

import numpy as np

from psvs_sim.experiments.lut.table import BandTable


def _table(n: int):
    z = np.arange(0.6, 1.21, 0.1)
    g = np.arange(n) - n // 2
    i, j = (a.ravel() for a in np.meshgrid(g, g))
    x, y = i * 0.3 / n, j * 0.3 / n
    uL = np.stack([320 + 400 * x / zk for zk in z])
    vL = np.stack([240 + 400 * y / zk for zk in z])
    uR = uL + 40 + np.stack([np.full(len(i), 3000 / zk) for zk in z])
    return BandTable("red", z, np.column_stack([i, j]), uL, vL, uR, vL.copy(), (640, 480))


def _median_us(fn, batches: int, per_batch: int) -> float:
    fn()
    times = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(per_batch):
            fn()
        times.append((time.perf_counter() - t0) / per_batch)
    return 1e6 * float(np.median(times))


def run(quick: bool) -> dict:
    rng = np.random.default_rng(0)
    x, y, z = rng.uniform(-0.05, 0.05, 1000), rng.uniform(-0.05, 0.05, 1000), rng.uniform(0.62, 1.18, 1000)
    uL, vL = 320 + 400 * x / z, 240 + 400 * y / z
    d = 40 + 3000 / z
    batches, per = (9, 50) if quick else (31, 200)
    out = {}
    for name, n in (("sparse", 13), ("dense", 51)):
        t = _table(n)
        one = (uL[:1], vL[:1], d[:1])
        out[f"lut_lookup_us_{name}"] = _median_us(lambda: t.lookup(*one), batches, per)
        out[f"lut_lookup_batch1000_us_per_match_{name}"] = _median_us(lambda: t.lookup(uL, vL, d), batches, max(per // 20, 3)) / 1000
    out["lut_lookup_us"] = out["lut_lookup_us_sparse"]
    out["lut_lookup_dense_over_sparse"] = out["lut_lookup_us_dense"] / out["lut_lookup_us_sparse"]
    return out
