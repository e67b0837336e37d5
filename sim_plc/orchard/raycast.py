"""Vectorised ray caster: a 2D LiDAR moving down the alley, scan plane across the rows.

The sensor sits at height h on the sprayer's centre line with its x axis
pointing at the ground (seed 000). A beam at angle a (from x, positive towards
the sprayer's right) leaves at world angle phi = a + tilt; a point at range r
is at lateral y = r sin(phi), height z = h - r cos(phi).

Canopies are hit by projecting their near surface (y = yc - R(s, z), sampled
finely in z) into beam space and keeping the nearest sample per beam (a
z-buffer), so occlusion between canopy parts and between trees is exact up to
the sampling. Holes: the canopy lets a share of beams in (they return from
inside, up to the centre plane) and a smaller share through; which beams do
is a fixed function of where they hit, so holes stay put from scan to scan.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim_plc.orchard.model import Orchard, TreeRows, half_width

DZ_SAMPLE = 0.004     # canopy surface sampling step in z (m): finer than one beam step at 1 m
HOLE_CELL = 0.03      # size of a canopy hole (m)


@dataclass(frozen=True)
class LidarMount:
    height_m: float = 2.05
    tilt_deg: float = 0.0             # roll of the scan plane about the travel axis (+: x axis towards right)
    beams: int = 1081
    angle_min_rad: float = float(np.deg2rad(-135.0))
    angle_increment_rad: float = float(np.deg2rad(0.25))
    range_min_m: float = 0.06
    range_max_m: float = 10.0
    rate_hz: float = 40.0

    def angles(self) -> np.ndarray:
        return self.angle_min_rad + self.angle_increment_rad * np.arange(self.beams)


@dataclass(frozen=True)
class LidarErrors:
    noise_m: float = 0.02                 # 1-sigma range noise
    dropout: float = 0.0                  # share of beams returning nothing, at random
    dead_sector: tuple[int, int] | None = None   # beams [first, last) always zero (a faulty sensor)
    seed: int = 7


def cast_scans(orchard: Orchard, s: np.ndarray, mount: LidarMount = LidarMount(),
               errors: LidarErrors = LidarErrors(), chunk: int = 3000) -> np.ndarray:
    """Ranges (len(s) x beams, float32 m, 0 = no return) for sensor positions s (ascending)."""
    s = np.asarray(s, float)
    out = np.empty((len(s), mount.beams), np.float32)
    rng = np.random.default_rng(errors.seed)
    for a in range(0, len(s), chunk):
        out[a:a + chunk] = _cast_chunk(orchard, s[a:a + chunk], mount, errors, rng)
    return out


def _cast_chunk(orchard: Orchard, s: np.ndarray, mount: LidarMount, errors: LidarErrors,
                rng: np.random.Generator) -> np.ndarray:
    rows = orchard.rows
    phi = mount.angles() + np.deg2rad(mount.tilt_deg)
    sin_p, cos_p = np.sin(phi), np.cos(phi)
    K, B = len(s), mount.beams
    h = mount.height_m

    ground = np.where(cos_p > 1e-9, h / np.where(cos_p > 1e-9, cos_p, 1.0), np.inf)
    r = np.broadcast_to(ground, (K, B)).copy()

    near = rows.row == 0
    r_near = _canopy_zbuffer(rows, np.flatnonzero(near & rows.present), s, mount, phi)
    _apply_holes(r_near, s, phi, sin_p, cos_p, h, orchard)
    np.minimum(r, r_near, out=r)
    if (~near).any():
        np.minimum(r, _canopy_zbuffer(rows, np.flatnonzero(~near & rows.present), s, mount, phi), out=r)
    trunks = np.flatnonzero(near & rows.present)
    _vertical_faces(r, s, rows.s_c[trunks], rows.side[trunks] * 1.0, rows.y_c[trunks],
                    np.full(len(trunks), rows.trunk_radius), rows.base[trunks] + 0.25, sin_p, cos_p, h,
                    round_section=True)
    if orchard.posts:
        p = orchard.posts
        _vertical_faces(r, s, np.array([q.s for q in p]), np.array([q.side * 1.0 for q in p]),
                        np.array([q.y for q in p]), np.array([q.width / 2 for q in p]),
                        np.array([q.height for q in p]), sin_p, cos_p, h, round_section=False)

    if errors.noise_m > 0:
        r += rng.normal(0.0, errors.noise_m, r.shape)
    bad = ~np.isfinite(r) | (r < mount.range_min_m) | (r > mount.range_max_m)
    if errors.dropout > 0:
        bad |= rng.random(r.shape) < errors.dropout
    if errors.dead_sector is not None:
        bad[:, errors.dead_sector[0]:errors.dead_sector[1]] = True
    r[bad] = 0.0
    return (np.round(r * 1000.0) / 1000.0).astype(np.float32)   # the sensor reports whole mm


def _pairs(s: np.ndarray, centre: np.ndarray, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All (scan, object) pairs with |s_k - centre_j| < reach_j, as two index arrays."""
    lo = np.searchsorted(s, centre - reach, "left")
    hi = np.searchsorted(s, centre + reach, "right")
    n = np.clip(hi - lo, 0, None)
    obj = np.repeat(np.arange(len(centre)), n)
    starts = np.repeat(lo - np.concatenate(([0], np.cumsum(n)[:-1])), n)
    scan = starts + np.arange(n.sum())
    return scan, obj


def _canopy_zbuffer(rows: TreeRows, trees: np.ndarray, s: np.ndarray, mount: LidarMount,
                    phi: np.ndarray) -> np.ndarray:
    K, B = len(s), mount.beams
    hit = np.full(K * B, np.inf)
    if len(trees) == 0 or K == 0:
        return hit.reshape(K, B)
    reach = rows.half_length[trees] * (1.0 + rows.irregularity)
    scan, j = _pairs(s, rows.s_c[trees], reach)
    tree = trees[j]
    z = np.arange(DZ_SAMPLE / 2, rows.height[trees].max(), DZ_SAMPLE)
    h = mount.height_m
    step = 256   # pairs per block: bounds memory at ~256 x 1000 samples
    for a in range(0, len(scan), step):
        k, i = scan[a:a + step], tree[a:a + step]
        R = half_width(rows, i[:, None], s[k][:, None], z[None, :])
        sel = R > 0
        kk = np.broadcast_to(k[:, None], R.shape)[sel]
        ii = np.broadcast_to(i[:, None], R.shape)[sel]
        zz = np.broadcast_to(z[None, :], R.shape)[sel]
        y = rows.side[ii] * (rows.y_c[ii] - R[sel])
        down = h - zz
        ang = np.arctan2(y, down)
        b = np.rint((ang - phi[0]) / mount.angle_increment_rad).astype(np.int64)
        ok = (b >= 0) & (b < B)
        np.minimum.at(hit, kk[ok] * B + b[ok], np.hypot(y, down)[ok])
    hit = hit.reshape(K, B)
    # a beam the surface samples straddled without landing on: close one-beam gaps
    left, mid, right = hit[:, :-2], hit[:, 1:-1], hit[:, 2:]
    with np.errstate(invalid="ignore"):
        gap = np.isinf(mid) & np.isfinite(left) & np.isfinite(right) & (np.abs(left - right) < 0.05)
    mid[gap] = 0.5 * (left[gap] + right[gap])
    return hit


def _hash01(*ints: np.ndarray) -> np.ndarray:
    """A fixed pseudo-random number in [0, 1) per integer tuple (splitmix-style mixing)."""
    x = np.zeros(np.broadcast(*ints).shape, np.uint64)
    for n, v in enumerate(ints):
        x ^= (np.asarray(v).astype(np.int64).astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15 * (n + 1) % 2**64))
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x ^= x >> np.uint64(31)
    return (x >> np.uint64(11)).astype(np.float64) / float(2**53)


def _apply_holes(r_near: np.ndarray, s: np.ndarray, phi: np.ndarray, sin_p: np.ndarray,
                 cos_p: np.ndarray, h: float, orchard: Orchard) -> None:
    c = orchard.config
    k, b = np.nonzero(np.isfinite(r_near))
    rr = r_near[k, b]
    y, z = rr * sin_p[b], h - rr * cos_p[b]
    ix = np.floor(s[k] / HOLE_CELL)
    iz = np.floor(z / HOLE_CELL)
    side = np.sign(y)
    u = _hash01(ix, iz, side)
    through = u < c.pass_through
    enter = (u >= c.pass_through) & (u < c.porosity)
    # lateral distance of the row's centre line on that side
    alley = c.row_spacing_m / 2.0
    centre = np.where(side > 0, alley - c.sprayer_offset_m, alley + c.sprayer_offset_m)
    depth = np.clip((centre - np.abs(y)) / np.maximum(np.abs(sin_p[b]), 0.2), 0.0, None)
    frac = _hash01(ix, iz, side, np.ones_like(ix))
    inner = rr + frac * depth
    # a beam that enters returns from inside the canopy: keep only points that are inside it
    rows = orchard.rows
    yi, zi = inner * sin_p[b], h - inner * cos_p[b]
    tree = _nearest_tree(rows, s[k], side)
    inside = half_width(rows, tree, s[k], zi) >= np.abs(np.abs(yi) - rows.y_c[tree])
    rr = np.where(enter & inside, inner, rr)
    rr = np.where(through, np.inf, rr)
    r_near[k, b] = rr


def _nearest_tree(rows: TreeRows, s: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Index of the near-row tree on `side` whose centre is closest along the track to s."""
    out = np.zeros(len(s), np.int64)
    for sg in (-1, 1):
        ids = np.flatnonzero((rows.row == 0) & (rows.side == sg))
        ids = ids[np.argsort(rows.s_c[ids])]
        m = side == sg
        j = np.clip(np.searchsorted(rows.s_c[ids], s[m]), 1, len(ids) - 1)
        left_closer = np.abs(s[m] - rows.s_c[ids[j - 1]]) < np.abs(s[m] - rows.s_c[ids[j]])
        out[m] = ids[np.where(left_closer, j - 1, j)]
    return out


def _vertical_faces(r: np.ndarray, s: np.ndarray, centre: np.ndarray, side: np.ndarray,
                    y_c: np.ndarray, radius: np.ndarray, top: np.ndarray, sin_p: np.ndarray,
                    cos_p: np.ndarray, h: float, round_section: bool) -> None:
    """Trunks (round) and posts (square): the face towards the sensor, from the ground to `top`."""
    scan, j = _pairs(s, centre, radius)
    if len(scan) == 0:
        return
    ds = s[scan] - centre[j]
    half = np.sqrt(np.clip(radius[j] ** 2 - ds ** 2, 0.0, None)) if round_section else radius[j]
    face = side[j] * (y_c[j] - half)                      # signed lateral of the face
    with np.errstate(divide="ignore", invalid="ignore"):
        rng_ = face[:, None] / sin_p[None, :]
    z = h - rng_ * cos_p[None, :]
    ok = (rng_ > 0) & (z >= 0) & (z <= top[j][:, None])
    cand = np.where(ok, rng_, np.inf)
    np.minimum.at(r, scan, cand)
