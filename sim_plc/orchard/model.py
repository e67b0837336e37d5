"""Orchard geometry: tree rows with irregular canopies, trunks, missing trees, a post.

Frame: s along the sprayer's travel (m), y lateral (m, > 0 to the right of the
sprayer), z height above the ground (m). The sprayer drives along y = 0.

Each canopy is a solid described by its lateral half-width R(s, z) >= 0 about
the tree's centre line y = yc: the canopy occupies |y - yc| <= R(s, z). The
horizontal cross-section at height z is an ellipse of semi-axes L*p(u) along
the row and W*p(u) across it, p a rounded-box (superellipse) height profile,
modulated by a smooth irregularity so no two trees are alike.

Truth volume (what seed 000 II-D measures): V = integral of 2 R(s, z) ds dz,
i.e. the lateral depth from the canopy surface to the tree's centre plane,
doubled for the unseen side, integrated over the along-row extent and height.
Section volumes split the same integral at the plane's three equal height
bands (0-4/3, 4/3-8/3, 8/3-4 m for a 4 m plane).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class OrchardConfig:
    trees: int = 45                       # trees per row
    tree_spacing_m: float = 2.0           # along the row
    row_spacing_m: float = 4.5            # between row centre lines
    sprayer_offset_m: float = 0.08        # sprayer's lateral offset from the alley centre (>0: towards right)
    lead_in_m: float = 2.0                # track before the first tree centre
    lead_out_m: float = 2.0               # track after the last tree centre (45 trees: a 92 m run)
    missing_right: tuple[int, ...] = (11, 30)   # indices of dead / absent trees
    missing_left: tuple[int, ...] = (7, 38)
    height_range_m: tuple[float, float] = (2.9, 3.8)
    base_range_m: tuple[float, float] = (0.55, 0.85)     # canopy base above ground
    half_width_range_m: tuple[float, float] = (0.55, 0.8)   # across the row
    half_length_range_m: tuple[float, float] = (0.6, 0.78)  # along the row
    planting_jitter_m: float = 0.03
    trunk_radius_m: float = 0.06
    irregularity: float = 0.10            # relative amplitude of canopy lobes
    porosity: float = 0.12                # share of beams that enter the canopy before returning
    pass_through: float = 0.02            # share of beams that cross the whole canopy
    post_after_tree: int = 20             # a thin post in the gap after this right-row tree (-1: none)
    post_width_m: float = 0.03
    post_height_m: float = 2.6
    far_rows: bool = True                 # the rows behind the near ones
    plane_height_m: float = 4.0           # for the truth's three height sections
    seed: int = 4


@dataclass(frozen=True)
class TreeRows:
    """All trees of all rows as parallel arrays (one entry per tree)."""
    side: np.ndarray        # +1 right, -1 left
    row: np.ndarray         # 0 near row, 1 far row
    index: np.ndarray       # index along its row
    present: np.ndarray     # bool
    s_c: np.ndarray         # along-track centre (m)
    y_c: np.ndarray         # lateral distance of the centre line (m, > 0)
    height: np.ndarray      # canopy top (m)
    base: np.ndarray        # canopy base (m)
    half_width: np.ndarray  # W (m)
    half_length: np.ndarray  # L (m)
    phase: np.ndarray       # (n, 4) irregularity phases
    trunk_radius: float
    irregularity: float

    def __len__(self) -> int:
        return len(self.s_c)


@dataclass(frozen=True)
class Post:
    s: float
    y: float      # lateral of the post's centre (m, > 0)
    side: int
    width: float
    height: float


@dataclass(frozen=True)
class Orchard:
    config: OrchardConfig
    rows: TreeRows
    posts: tuple[Post, ...] = field(default_factory=tuple)

    @property
    def track_length_m(self) -> float:
        c = self.config
        return c.lead_in_m + (c.trees - 1) * c.tree_spacing_m + c.lead_out_m


U_WIDEST = 0.42     # relative height of the widest part of the canopy
PROFILE_POWER = 3.0  # superellipse exponent: 2 = ellipse, larger = boxier (trained hedge-like trees)


def profile(u: np.ndarray) -> np.ndarray:
    """Relative canopy size at relative height u in [0, 1] (0 outside)."""
    half = np.where(u < U_WIDEST, U_WIDEST, 1.0 - U_WIDEST)
    a = np.clip(np.abs(u - U_WIDEST) / half, 0.0, 1.0)
    p = np.power(np.clip(1.0 - a ** PROFILE_POWER, 0.0, 1.0), 1.0 / PROFILE_POWER)
    return np.where((u >= 0.0) & (u <= 1.0), p, 0.0)


def half_width(rows: TreeRows, i: np.ndarray, s: np.ndarray, z: np.ndarray) -> np.ndarray:
    """R(s, z) of tree(s) i, broadcast over i, s, z; 0 outside the canopy and for absent trees."""
    base, top = rows.base[i], rows.height[i]
    u = (z - base) / (top - base)
    p = profile(u)
    ph = rows.phase[i]
    ds = s - rows.s_c[i]
    k = rows.irregularity
    lobes = 1.0 + k * np.sin(5.0 * ds + ph[..., 0]) * np.cos(3.1 * z + ph[..., 1]) \
        + 0.6 * k * np.sin(4.3 * z + ph[..., 2])
    along = rows.half_length[i] * p * (1.0 + 0.5 * k * np.sin(2.7 * z + ph[..., 3]))
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(along > 0, 1.0 - (ds / np.where(along > 0, along, 1.0)) ** 2, -1.0)
    r = rows.half_width[i] * p * lobes * np.sqrt(np.clip(e, 0.0, None))
    return np.where(rows.present[i] & (e > 0), r, 0.0)


def build_orchard(config: OrchardConfig = OrchardConfig()) -> Orchard:
    """Place the near rows (left, right) and, if asked, the far rows behind them."""
    rng = np.random.default_rng(config.seed)
    c = config
    alley = c.row_spacing_m / 2.0
    lateral = {+1: alley - c.sprayer_offset_m, -1: alley + c.sprayer_offset_m}
    missing = {+1: set(c.missing_right), -1: set(c.missing_left)}
    cols: dict[str, list] = {k: [] for k in ("side", "row", "index", "present", "s_c", "y_c", "height",
                                            "base", "half_width", "half_length", "phase")}
    for row in (0, 1) if c.far_rows else (0,):
        for side in (-1, +1):
            n = c.trees
            idx = np.arange(n)
            cols["side"].append(np.full(n, side))
            cols["row"].append(np.full(n, row))
            cols["index"].append(idx)
            present = np.ones(n, bool)
            if row == 0:
                present[[i for i in missing[side] if 0 <= i < n]] = False
            cols["present"].append(present)
            cols["s_c"].append(c.lead_in_m + idx * c.tree_spacing_m + rng.normal(0, c.planting_jitter_m, n))
            cols["y_c"].append(lateral[side] + row * c.row_spacing_m + rng.normal(0, c.planting_jitter_m, n))
            cols["height"].append(rng.uniform(*c.height_range_m, n))
            cols["base"].append(rng.uniform(*c.base_range_m, n))
            cols["half_width"].append(rng.uniform(*c.half_width_range_m, n))
            cols["half_length"].append(rng.uniform(*c.half_length_range_m, n))
            cols["phase"].append(rng.uniform(0, 2 * np.pi, (n, 4)))
    arrays = {k: np.concatenate(v) for k, v in cols.items()}
    rows = TreeRows(trunk_radius=c.trunk_radius_m, irregularity=c.irregularity, **arrays)
    posts: tuple[Post, ...] = ()
    if 0 <= c.post_after_tree < c.trees - 1:
        s = c.lead_in_m + (c.post_after_tree + 0.5) * c.tree_spacing_m
        posts = (Post(s=s, y=lateral[+1], side=+1, width=c.post_width_m, height=c.post_height_m),)
    return Orchard(config=c, rows=rows, posts=posts)


def canopy_extent(rows: TreeRows, i: int) -> tuple[float, float]:
    """Along-track extent (s_min, s_max) of tree i's canopy, sampled finely."""
    s, z = _grid(rows, i, 0.005)
    r = half_width(rows, np.array(i), s[:, None], z[None, :])
    occupied = np.any(r > 0, axis=1)
    if not occupied.any():
        return float(rows.s_c[i]), float(rows.s_c[i])
    return float(s[occupied][0]), float(s[occupied][-1])


def truth_volumes(rows: TreeRows, i: int, plane_height_m: float, step_m: float = 0.01
                  ) -> tuple[float, tuple[float, float, float]]:
    """Total and per-section envelope volume  V = integral 2 R ds dz  (m3)."""
    s, z = _grid(rows, i, step_m)
    r = half_width(rows, np.array(i), s[:, None], z[None, :])
    per_z = 2.0 * r.sum(axis=0) * step_m * step_m
    bands = np.clip((z / (plane_height_m / 3.0)).astype(int), 0, 2)
    sections = tuple(float(per_z[bands == b].sum()) for b in range(3))
    return float(sum(sections)), sections  # type: ignore[return-value]


def _grid(rows: TreeRows, i: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    reach = rows.half_length[i] * (1.0 + rows.irregularity)
    s = rows.s_c[i] + np.arange(-reach, reach + step / 2, step) + step / 2
    z = np.arange(rows.base[i], rows.height[i], step) + step / 2
    return s, z
