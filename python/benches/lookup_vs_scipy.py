"""Table.lookup against scipy's RegularGridInterpolator on the same nodes.

    python python/benches/lookup_vs_scipy.py [--points 1000000] [--reps 5]

Throughput on random points over the whole shipped table (median of --reps
runs, all measured in this one run, interleaved), then the accuracy of each
method against the independent off-grid references in tests/fixtures (8,811
points, 4e6 paths each). Results go in docs/BENCHMARKS.md with the machine.

OpenBLAS (under numpy and scipy) is held to one thread unless
OPENBLAS_NUM_THREADS is set: its idle worker threads spin after each scipy
call and took 3-6 % of a 2-vCPU machine away from whichever method ran next
(measured here with perf; scipy's own timings did not change).
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from scipy.interpolate import RegularGridInterpolator

import lanecast

ROOT = Path(__file__).resolve().parents[2]


def references():
    pairs = {}
    with open(ROOT / "tests/fixtures/offgrid_pairs.csv") as f:
        for r in csv.DictReader(f):
            pairs[r["pair"]] = r
    pts = []
    with open(ROOT / "tests/fixtures/offgrid_points.csv") as f:
        for r in csv.DictReader(f):
            c = pairs[r["pair"]]
            d = float(c["d_start"]) + int(r["k"]) * float(c["d_step"])
            n = int(c["paths"])
            pts.append((float(c["mu"]), float(c["sigma"]), d, int(r["hits"]) / n, n))
    return np.array(pts)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--reps", type=int, default=5)
    a = ap.parse_args()

    t = lanecast.Table.default()
    ax, nodes = t.axes, t.to_numpy()
    grid = (ax["mu"], ax["sigma"], ax["d"])
    rgi = {m: RegularGridInterpolator(grid, nodes, method=m) for m in ("linear", "cubic")}
    rng = np.random.default_rng(2026)
    n = a.points
    mu, sigma, d = rng.uniform(-6, 2, n), rng.uniform(0, 2, n), rng.uniform(0, 1, n)
    xyz = np.stack([mu, sigma, d], axis=1)

    methods = {
        "lanecast cubic, 1 thread": lambda: t.lookup(mu, sigma, d, threads=1),
        "lanecast cubic, all threads": lambda: t.lookup(mu, sigma, d),
        "lanecast trilinear, all threads": lambda: t.lookup(mu, sigma, d, interp="trilinear"),
        "scipy RGI linear": lambda: rgi["linear"](xyz),
        "scipy RGI cubic": lambda: rgi["cubic"](xyz),
    }
    times = {k: [] for k in methods}
    for _ in range(a.reps):
        for k, f in methods.items():
            t0 = time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t0)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"numpy {np.__version__}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}, "
          f"lanecast {lanecast.__version__}; {n} random points, median of {a.reps}")
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{'method':34} {'ns/point':>9} {'Mpoints/s':>10}")
    for k, v in med.items():
        print(f"{k:34} {v / n * 1e9:9.1f} {n / v / 1e6:10.2f}")
    best = med["lanecast cubic, all threads"]
    print(f"lanecast cubic (all threads) vs RGI linear: {med['scipy RGI linear'] / best:.1f}x; "
          f"vs RGI cubic: {med['scipy RGI cubic'] / best:.1f}x")

    ref = references()
    ok = ref[:, 1] >= 0.1
    p_ref, se = ref[:, 3], np.sqrt(ref[:, 3] * (1 - ref[:, 3]) / ref[:, 4])
    got = {
        "lanecast cubic": t.lookup(ref[:, 0], ref[:, 1], ref[:, 2]),
        "lanecast trilinear": t.lookup(ref[:, 0], ref[:, 1], ref[:, 2], interp="trilinear"),
        "scipy RGI linear": rgi["linear"](ref[:, :3]),
        "scipy RGI cubic": np.clip(rgi["cubic"](ref[:, :3]), 0.0, 1.0),
    }
    print(f"\naccuracy on {ok.sum()} off-grid references with sigma >= 0.1 (|p - p_ref|)")
    print(f"{'method':22} {'median':>9} {'p99':>9} {'max':>9} {'beyond 1e-3+3SE':>16}")
    for k, p in got.items():
        e = np.abs(p - p_ref)[ok]
        beyond = int((e > 1e-3 + 3 * se[ok]).sum())
        print(f"{k:22} {np.median(e):9.2e} {np.quantile(e, 0.99):9.2e} {e.max():9.2e} {beyond:16d}")


if __name__ == "__main__":
    main()
