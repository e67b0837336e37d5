"""The analyser on simulated cards (sim_plc.wsp) against their truth, several seeds each."""
from __future__ import annotations

import numpy as np
import pytest

from gateway.wsp.cards import analyze_image
from gateway.wsp.droplets import volume_quantile
from gateway.wsp.image_io import ScanImage
from sim_plc.wsp.card import simulate_card
from sim_plc.wsp.scan import PHONE, SCANNER, compose

SEEDS = (11, 12, 13)


def _scan(coverages, seed, degradation=SCANNER, dpi_in_file=True):
    rng = np.random.default_rng(seed)
    cards = [simulate_card(c, rng) for c in coverages]
    img, truth = compose(cards, rng, degradation, dpi_in_file=dpi_in_file)
    from pathlib import Path
    found = analyze_image(ScanImage(Path(f"sim-{seed}.png"), img, truth.dpi))
    assert [o.error for o in found] == [None] * len(cards)
    return found, truth


@pytest.mark.parametrize("seed", SEEDS)
def test_coverage_within_one_point_from_1_to_80_percent(seed):
    found, truth = _scan((0.01, 0.05, 0.15, 0.3, 0.5, 0.8), seed)
    for o, t in zip(found, truth.cards):
        assert abs(o.result.coverage_pct - t.coverage_pct) <= 1.0, (o.name, o.result.coverage_pct, t.coverage_pct)
        assert abs(o.result.width_mm - t.width_mm) < 0.3 and abs(o.result.height_mm - t.height_mm) < 0.3


@pytest.mark.parametrize("seed", SEEDS)
def test_phone_photo_without_dpi_uses_the_card_size(seed):
    found, truth = _scan((0.03, 0.4), seed, PHONE, dpi_in_file=False)
    for o, t in zip(found, truth.cards):
        assert o.scale_from == "card size"
        assert abs(o.result.coverage_pct - t.coverage_pct) <= 1.0, (o.result.coverage_pct, t.coverage_pct)


@pytest.mark.parametrize("seed", SEEDS)
def test_count_within_5_percent_and_dv05_within_10_percent_below_15_percent(seed):
    found, truth = _scan((0.01, 0.03, 0.05, 0.08, 0.12, 0.145), seed)
    for o, t in zip(found, truth.cards):
        r = o.result
        assert r.reliable
        assert abs(r.stain_count / t.stain_count - 1.0) <= 0.05, (r.stain_count, t.stain_count)
        dv05 = volume_quantile(t.droplets_m, 0.5)
        assert abs(r.dv05_m / dv05 - 1.0) <= 0.10, (r.dv05_m, dv05)
        assert r.dv01_m < r.dv05_m < r.dv09_m


def test_merged_stains_are_flagged_and_coverage_kept():
    found, truth = _scan((0.25,), 21)
    r = found[0].result
    assert not r.reliable and "unreliable" in r.note and "coverage is valid" in r.note
    assert abs(r.coverage_pct - truth.cards[0].coverage_pct) <= 1.0
