"""Plane pictures (seed 000 Figs. 3, 9, 10): cells coloured by distance, tree limits, point counts.

Columns are resampled to the plane resolution along the track (the nearest
point per cell wins), so the picture has true proportions at any speed.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LinearSegmentedColormap  # noqa: E402

from gateway.canopy.params import CanopyParams  # noqa: E402
from gateway.canopy.planes import Plane  # noqa: E402

# seed 000 Fig. 3: blue, cyan, green, yellow, red in ascending order of distance
SEED_CMAP = LinearSegmentedColormap.from_list("seed000", ["#0000ff", "#00ffff", "#00ff00", "#ffff00", "#ff0000"])


def resample_along(plane: Plane, distance_m: np.ndarray, params: CanopyParams) -> tuple[np.ndarray, float]:
    """(rows, bins) image of lateral distances, one bin per resolution step of travel; and its start."""
    d = np.asarray(distance_m, float)
    if len(d) == 0:
        return np.full((params.rows, 0), np.inf, np.float32), 0.0
    d0 = float(d.min())
    bins = np.floor((d - d0) / params.resolution_m).astype(np.int64)
    nb = int(bins.max()) + 1
    img = np.full((nb, params.rows), np.inf, np.float32)
    np.minimum.at(img, bins, plane.near_m)
    return img.T, d0


def write_plane_png(path: str | Path, plane: Plane, distance_m: np.ndarray,
                    segments: list[tuple[int, int]], params: CanopyParams) -> Path:
    """The plane (height up, travel to the right) with tree starts (blue) and ends (red), and counts."""
    path = Path(path)
    img, d0 = resample_along(plane, distance_m, params)
    length = img.shape[1] * params.resolution_m
    width_in = float(np.clip(length / 4.0, 6.0, 60.0))
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(width_in, 4.2), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    masked = np.ma.masked_invalid(np.where(np.isfinite(img), img, np.nan))
    cmap = SEED_CMAP.with_extremes(bad="white")
    im = ax.imshow(masked, origin="lower", cmap=cmap, vmin=params.min_lateral_m, vmax=params.max_lateral_m,
                   extent=(d0, d0 + length, 0.0, params.plane_height_m), aspect="auto", interpolation="nearest")
    d = np.asarray(distance_m, float)
    for a, b in segments:
        ax.axvline(d[a], color="blue", lw=0.8)
        ax.axvline(d[b], color="red", lw=0.8)
    for h in (params.plane_height_m / 3, 2 * params.plane_height_m / 3):
        ax.axhline(h, color="0.5", lw=0.5, ls=":")
    ax.set_ylabel("height (m)")
    ax.set_title(f"{plane.side} plane: {len(segments)} trees")
    fig.colorbar(im, ax=ax, pad=0.005, fraction=0.01, label="distance (m)")
    ax2.plot(d, plane.counts(), lw=0.6, color="k")
    ax2.set_ylabel("points")
    ax2.set_xlabel("distance along the track (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
