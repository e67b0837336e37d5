"""How fast the water-sensitive paper chain runs: rendering a card (sim_plc.wsp.card) and
analysing it (gateway.wsp), per card at the trial's coverages and dpi; then `sprayer wsp trial`
whole (closed-loop passes, cards, scans) with --trial-trees trees per speed. Prints figures.

    .venv/bin/python bench/bench_wsp.py [--dpi 300 600] [--repeat 3] [--trial-trees 2]
"""
from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
from pathlib import Path

import numpy as np

from gateway.wsp.cards import analyze_image
from gateway.wsp.image_io import ScanImage
from sim_plc.wsp.card import simulate_card
from sim_plc.wsp.scan import SCANNER, compose

COVERAGES = (0.05, 0.3, 0.8)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dpi", type=float, nargs="+", default=[300.0, 600.0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--trial-trees", type=int, default=2, help="0: skip the whole trial")
    args = ap.parse_args()
    print("| dpi | coverage | render (s/card) | analyse (s/card) | stains drawn |")
    print("| --- | --- | --- | --- | --- |")
    for dpi in args.dpi:
        for cov in COVERAGES:
            rng = np.random.default_rng(1)
            render, analyse, drawn = [], [], 0
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                card = simulate_card(cov, rng, dpi=dpi)
                render.append(time.perf_counter() - t0)
                drawn = card.truth.stain_count
                img, truth = compose([card], rng, SCANNER)
                t0 = time.perf_counter()
                analyze_image(ScanImage(Path("bench.png"), img, truth.dpi))
                analyse.append(time.perf_counter() - t0)
            print(f"| {dpi:g} | {cov * 100:g} % | {min(render):.2f} | {min(analyse):.2f} | {drawn} |", flush=True)
    if args.trial_trees:
        from sprayer.cli import main as cli
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):
                cli(["wsp", "trial", "--out", tmp, "--trees", str(args.trial_trees), "--dpi", f"{args.dpi[0]:g}"])
            dt = time.perf_counter() - t0
        n = 27 * args.trial_trees
        print(f"\nsprayer wsp trial, {args.trial_trees} trees per speed at {args.dpi[0]:g} dpi: {n} cards in "
              f"{dt:.1f} s ({dt / n:.2f} s per card, the three closed-loop passes included)")


if __name__ == "__main__":
    main()
