"""One water-sensitive paper card: droplets of a known spectrum land, each leaves a
blue stain on the yellow paper; the truth (droplets, coverage) is kept beside it.

The stain of a droplet of diameter D on water-sensitive paper is larger by the paper's
spread factor. We use the relation DepositScan uses (Zhu, Salyani & Fox 2011,
"A portable scanning system for evaluation of spray deposit distribution", Computers
and Electronics in Agriculture 76:38-43): D = 0.95 * Ds^0.910, D and Ds in um, i.e.
a spread factor Ds/D from about 1.6 (50 um) to 2.0 (1 mm). The analyser in the gateway
inverts the same published relation; this is its forward direction.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

SUPERSAMPLE = 4          # sub-pixels per pixel side when drawing stains
PAPER_RGB = (236, 214, 58)   # unsprayed water-sensitive paper, as a flatbed scanner sees it
STAIN_RGB = (28, 46, 122)    # a dried stain: dark blue


class CardError(ValueError):
    """A card parameter that makes no sense; the message names it."""


def stain_diameter_m(droplet_m: np.ndarray) -> np.ndarray:
    """Stain diameter of droplets (m) by Zhu et al. 2011: Ds = (D / 0.95)^(1 / 0.910), in um."""
    d_um = np.asarray(droplet_m, dtype=float) * 1e6
    return (d_um / 0.95) ** (1.0 / 0.910) * 1e-6


@dataclass(frozen=True)
class Spectrum:
    """Droplet diameters by number: log-normal, truncated to [d_min, d_max] (m).

    The lower bound stands for what a 600 dpi scan resolves: a 100 um droplet leaves a
    ~170 um stain, four pixels across."""
    nmd_m: float = 170e-6        # number median diameter (m)
    gsd: float = 1.45            # geometric standard deviation
    d_min_m: float = 100e-6
    d_max_m: float = 900e-6

    def validate(self) -> None:
        if not 0 < self.d_min_m < self.d_max_m:
            raise CardError(f"spectrum d_min_m = {self.d_min_m}, d_max_m = {self.d_max_m}: need 0 < d_min < d_max")
        if self.nmd_m <= 0 or self.gsd < 1.0:
            raise CardError(f"spectrum nmd_m = {self.nmd_m}, gsd = {self.gsd}: need nmd > 0 and gsd >= 1")

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        out = np.empty(0)
        while out.size < n:
            d = rng.lognormal(math.log(self.nmd_m), math.log(self.gsd), size=2 * (n - out.size) + 16)
            out = np.concatenate([out, d[(d >= self.d_min_m) & (d <= self.d_max_m)]])
        return out[:n]

    def mean_stain_area_m2(self, rng: np.random.Generator) -> float:
        ds = stain_diameter_m(self.draw(rng, 20000))
        return float(np.mean(math.pi / 4.0 * ds ** 2))


@dataclass(frozen=True)
class CardTruth:
    width_mm: float
    height_mm: float
    dpi: float
    droplets_m: np.ndarray       # diameters of the droplets whose centres lie on the card (m)
    centres_mm: np.ndarray       # (n, 2) x, y of those droplets on the card (mm)
    coverage_pct: float          # share of the card's area under a stain (%)

    @property
    def stain_count(self) -> int:
        return int(self.droplets_m.size)

    @property
    def stains_per_cm2(self) -> float:
        return self.stain_count / (self.width_mm * self.height_mm / 100.0)


@dataclass(frozen=True)
class Card:
    rgb: np.ndarray              # (h, w, 3) uint8, the card alone, long side vertical
    alpha: np.ndarray            # (h, w) float, stain share of each pixel
    truth: CardTruth


def droplets_for_coverage(coverage: float, area_mm2: float, spectrum: Spectrum, rng: np.random.Generator) -> int:
    """Droplet count that covers `coverage` (0..1) of the area on average, stains placed at random
    (Boolean model: covered share = 1 - exp(-n a / A))."""
    if not 0.0 <= coverage < 1.0:
        raise CardError(f"coverage = {coverage}: must be in [0, 1)")
    a_mm2 = spectrum.mean_stain_area_m2(rng) * 1e6
    return int(round(-math.log1p(-coverage) * area_mm2 / a_mm2))


def draw_discs(canvas: np.ndarray, cx: np.ndarray, cy: np.ndarray, r: np.ndarray) -> None:
    """Set to 1 every pixel of `canvas` whose centre (i + 0.5) lies within r of a disc's centre (cx, cy),
    all in pixels: exact discs (cv2.circle draws them up to half a pixel larger). Each disc is a run of
    pixels per row; the runs go into one difference array, summed along the rows."""
    h, w = canvas.shape
    cx, cy, r = (np.asarray(v, dtype=float) for v in (cx, cy, r))
    half = np.ceil(r).astype(np.int64) + 1
    rows = 2 * half + 1
    disc = np.repeat(np.arange(r.size), rows)                      # one entry per disc and row of its box
    off = np.arange(disc.size) - np.repeat(np.cumsum(rows) - rows + half, rows)
    iy = np.floor(cy).astype(np.int64)[disc] + off
    hw2 = r[disc] ** 2 - (iy + 0.5 - cy[disc]) ** 2
    ok = (hw2 >= 0) & (iy >= 0) & (iy < h)
    hw, c, iy = np.sqrt(hw2[ok]), cx[disc][ok], iy[ok]
    x0 = np.clip(np.ceil(c - hw - 0.5), 0, w).astype(np.int64)     # first and one past the last centre inside
    x1 = np.clip(np.floor(c + hw - 0.5) + 1, 0, w).astype(np.int64)
    run = x1 > x0
    iy = iy[run] * (w + 1)
    ends = np.concatenate([iy + x0[run], iy + x1[run]])
    sign = np.concatenate([np.ones(iy.size, np.float32), -np.ones(iy.size, np.float32)])
    diff = np.bincount(ends, weights=sign, minlength=h * (w + 1)).astype(np.float32).reshape(h, w + 1)
    canvas[np.cumsum(diff, axis=1)[:, :w] > 0.5] = 1


def render_card(droplets_m: np.ndarray, rng: np.random.Generator, *, width_mm: float = 26.0,
                height_mm: float = 76.0, dpi: float = 600.0) -> Card:
    """Stains of `droplets_m` at random places on a card (26 x 76 mm, the common size, by default).

    Droplets land uniformly over the card and a stain-wide rim around it, so the stains at
    the edges are cut as on a real card; the truth counts the droplets centred on the card."""
    if width_mm <= 0 or height_mm <= 0 or dpi <= 0:
        raise CardError(f"card {width_mm} x {height_mm} mm at {dpi} dpi: sizes and dpi must be > 0")
    droplets_m = np.asarray(droplets_m, dtype=float)
    px_per_mm = dpi / 25.4
    w, h = int(round(width_mm * px_per_mm)), int(round(height_mm * px_per_mm))
    r_mm = stain_diameter_m(droplets_m) * 1e3 / 2.0
    rim = float(r_mm.max()) if r_mm.size else 0.0
    xy = np.column_stack([rng.uniform(-rim, width_mm + rim, droplets_m.size),
                          rng.uniform(-rim, height_mm + rim, droplets_m.size)])
    s = SUPERSAMPLE
    big = np.zeros((h * s, w * s), dtype=np.uint8)
    scale = px_per_mm * s
    draw_discs(big, xy[:, 0] * scale, xy[:, 1] * scale, r_mm * scale)
    big *= 255
    alpha = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    on = (xy[:, 0] >= 0) & (xy[:, 0] < width_mm) & (xy[:, 1] >= 0) & (xy[:, 1] < height_mm)
    # texture of the paper: a faint low-frequency mottle, as real cards have
    mottle = cv2.GaussianBlur(rng.normal(0.0, 1.0, (h, w)).astype(np.float32), (0, 0), 6.0)
    mottle *= 0.012 / max(float(mottle.std()), 1e-9)
    paper = np.array(PAPER_RGB, np.float32) * (1.0 + mottle[..., None])
    stain = np.array(STAIN_RGB, np.float32)
    rgb = paper * (1.0 - alpha[..., None]) + stain * alpha[..., None]
    truth = CardTruth(width_mm, height_mm, dpi, droplets_m[on], xy[on], float(alpha.mean() * 100.0))
    return Card(np.clip(rgb, 0, 255).astype(np.uint8), alpha, truth)


def simulate_card(coverage: float, rng: np.random.Generator, spectrum: Spectrum = Spectrum(), *,
                  width_mm: float = 26.0, height_mm: float = 76.0, dpi: float = 600.0) -> Card:
    """A card sprayed to about `coverage` (0..1) with droplets from `spectrum`."""
    spectrum.validate()
    rim = float(stain_diameter_m(np.array([spectrum.d_max_m]))[0]) * 1e3 / 2.0
    # droplets also land on the rim around the card (render_card): as many more as its area
    area = (width_mm + 2 * rim) * (height_mm + 2 * rim)
    n = droplets_for_coverage(coverage, area, spectrum, rng)
    return render_card(spectrum.draw(rng, n), rng, width_mm=width_mm, height_mm=height_mm, dpi=dpi)
