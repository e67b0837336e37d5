"""The card simulator's truth is what it drew."""
from __future__ import annotations

import numpy as np
import pytest

from sim_plc.wsp.card import CardError, Spectrum, draw_discs, render_card, simulate_card, stain_diameter_m
from sim_plc.wsp.scan import PHONE, compose


def test_one_stain_has_the_area_of_its_disc():
    rng = np.random.default_rng(1)
    card = render_card(np.array([400e-6]), rng, width_mm=5.0, height_mm=5.0)
    ds_mm = stain_diameter_m(np.array([400e-6]))[0] * 1e3
    assert 1.8 < ds_mm / 0.4 < 2.0          # the spread factor of Zhu et al. 2011 at 400 um
    area_mm2 = card.alpha.sum() / (600 / 25.4) ** 2
    if card.truth.stain_count:               # its centre may land on the rim outside the card
        assert area_mm2 == pytest.approx(np.pi * ds_mm ** 2 / 4, rel=0.02)


@pytest.mark.parametrize("coverage", [0.02, 0.3, 0.8])
def test_coverage_is_close_to_the_target_and_equals_the_drawn_share(coverage):
    card = simulate_card(coverage, np.random.default_rng(3))
    assert card.truth.coverage_pct == pytest.approx(coverage * 100, abs=0.1 * coverage * 100 + 0.3)
    assert card.truth.coverage_pct == pytest.approx(card.alpha.mean() * 100)
    blue = card.rgb[..., 2].astype(float) - card.rgb[..., 0]
    assert (blue > 0).mean() == pytest.approx(coverage, abs=0.05)


def test_spectrum_is_truncated_and_bad_parameters_are_named():
    d = Spectrum().draw(np.random.default_rng(0), 5000)
    assert d.min() >= 100e-6 and d.max() <= 900e-6
    with pytest.raises(CardError, match="d_min_m"):
        simulate_card(0.1, np.random.default_rng(0), Spectrum(d_min_m=1e-3))
    with pytest.raises(CardError, match="coverage"):
        simulate_card(1.2, np.random.default_rng(0))


def test_compose_keeps_the_corners_of_each_card():
    rng = np.random.default_rng(4)
    cards = [simulate_card(0.05, rng, width_mm=10, height_mm=20) for _ in range(2)]
    img, truth = compose(cards, rng, PHONE)
    assert img.dtype == np.uint8 and len(truth.corners_px) == 2
    for c in truth.corners_px:
        x, y = c.mean(axis=0).astype(int)
        r, g, b = img[y, x].astype(int)
        assert r > b or b > r + 20        # the card's centre is paper or stain, not background grey


def test_drawn_discs_are_the_pixels_whose_centres_lie_within_the_radius():
    rng = np.random.default_rng(8)
    cx, cy = rng.uniform(-5, 65, 40), rng.uniform(-5, 45, 40)
    r = rng.uniform(0.3, 9.0, 40)
    canvas = np.zeros((40, 60), np.uint8)
    draw_discs(canvas, cx, cy, r)
    yy, xx = np.mgrid[0:40, 0:60] + 0.5
    want = ((xx[None] - cx[:, None, None]) ** 2 + (yy[None] - cy[:, None, None]) ** 2 <= r[:, None, None] ** 2).any(0)
    assert np.array_equal(canvas.astype(bool), want)
