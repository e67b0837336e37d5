"""Spraying by map: time per pose of the tree-map lookup, for maps of growing size.

    .venv/bin/python bench/bench_spraymap.py [--poses 2000]

The map feed writes at 40 Hz, so one lookup has 25 ms; a block of 40 rows of 250 trees
is 10,000 trees.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from gateway.spraymap.lookup import MapLookup, TreeMap, section_geometry


def block(trees: int, rows_spacing_m: float = 4.5, spacing_m: float = 2.0) -> TreeMap:
    per_row = 250
    rows = max(1, trees // per_row)
    k = np.arange(rows * per_row)
    rng = np.random.default_rng(1)
    return TreeMap(500_000.0 + (k // per_row) * rows_spacing_m, 4_300_000.0 + (k % per_row) * spacing_m,
                   rng.uniform(1.2, 1.6, k.size), rng.uniform(2.9, 3.8, k.size), rng.uniform(0.2, 0.8, (k.size, 3)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=2000)
    args = ap.parse_args()
    print("| trees in the map | us per pose: the feed's MapLookup | section_geometry, one pose | in bulk |")
    print("| --- | --- | --- | --- |")
    for trees in (250, 2500, 10_000):
        tmap = block(trees)
        n = np.linspace(4_300_000.0, 4_300_000.0 + 498.0, args.poses)
        e = np.full_like(n, 500_002.25)
        lookup = MapLookup(tmap)
        t0 = time.perf_counter()
        for i in range(args.poses):
            lookup.at(e[i], n[i], 0.0, lookahead_m=1.0)
        indexed = (time.perf_counter() - t0) / args.poses * 1e6
        t0 = time.perf_counter()
        for i in range(args.poses // 10):
            section_geometry(tmap, e[i], n[i], 0.0, lookahead_m=1.0)
        one = (time.perf_counter() - t0) / (args.poses // 10) * 1e6
        t0 = time.perf_counter()
        section_geometry(tmap, e, n, np.zeros_like(n), lookahead_m=1.0)
        bulk = (time.perf_counter() - t0) / args.poses * 1e6
        print(f"| {tmap.east_m.size:,} | {indexed:.0f} | {one:.0f} | {bulk:.1f} |")


if __name__ == "__main__":
    main()
