"""The as-applied map of a pass: one GeoJSON point per tree with what it received,
and the same as a PNG (colour: litres per m3 of canopy; size: litres)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from gateway.asapplied.pertree import SIDES, TreeDoses


def _num(v: float, nd: int) -> float | None:
    return round(float(v), nd) if math.isfinite(float(v)) else None


def geojson(lat_deg: np.ndarray, lon_deg: np.ndarray, side: np.ndarray, index: np.ndarray,
            volume_m3: np.ndarray, doses: TreeDoses, meta: dict | None = None) -> dict:
    """A FeatureCollection: per tree its litres (total and per section), l/m3 and volume."""
    feats = []
    for i in range(len(lat_deg)):
        feats.append({"type": "Feature",
                      "geometry": {"type": "Point", "coordinates": [round(float(lon_deg[i]), 9),
                                                                    round(float(lat_deg[i]), 9)]},
                      "properties": {"side": SIDES[int(side[i])], "index": int(index[i]),
                                     "volume_m3": _num(volume_m3[i], 4),
                                     "litres": _num(doses.litres[i], 4),
                                     "litres_per_section": [_num(v, 4) for v in doses.litres_sections[i]],
                                     "l_per_m3": _num(doses.l_per_m3[i], 4)}})
    props = {"total_l": round(doses.total_l, 4),
             "off_target_l": {s: round(float(doses.off_target_l[k]), 4) for k, s in enumerate(SIDES)}}
    props.update(meta or {})
    return {"type": "FeatureCollection", "properties": props, "features": feats}


def plot_map(east_m: np.ndarray, north_m: np.ndarray, doses: TreeDoses, path: Path, title: str,
             dose_l_per_m3: float | None = None) -> None:
    """Trees in UTM metres, coloured by l/m3 (centred on the dose where one was set)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 9))
    lpm3 = doses.l_per_m3
    ok = np.isfinite(lpm3)
    vmax = float(np.nanmax(lpm3)) if ok.any() else 1.0
    if dose_l_per_m3 is not None:
        vmax = max(vmax, 1.5 * dose_l_per_m3)
    size = 20 + 400 * doses.litres / max(float(doses.litres.max()), 1e-9) if doses.litres.size else 20
    ax.scatter(east_m[~ok], north_m[~ok], s=30, marker="x", color="0.5", label="no canopy volume")
    sc = ax.scatter(east_m[ok], north_m[ok], c=lpm3[ok], s=np.asarray(size)[ok] if np.ndim(size) else size,
                    cmap="viridis", vmin=0.0, vmax=vmax, edgecolor="k", linewidth=0.3)
    fig.colorbar(sc, ax=ax, label="litres per m3 of canopy" +
                 (f" (dose {dose_l_per_m3:g})" if dose_l_per_m3 is not None else ""))
    ax.set_aspect("equal")
    ax.set_xlabel("east (m, UTM)")
    ax.set_ylabel("north (m, UTM)")
    ax.set_title(f"{title}: {doses.litres.sum():.2f} l on {int(ok.sum())} trees, "
                 f"{doses.off_target_l.sum():.2f} l off target; size = litres", fontsize=9)
    ax.ticklabel_format(useOffset=False, style="plain")
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4))     # UTM eastings are long labels
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
