"""A survey's placed trees as the treemap message's trees (pure)."""
from __future__ import annotations

from typing import Sequence

from gateway.farmlink.messages import MappedTree
from gateway.geo.georef import PlacedTree


def _side(tree: object) -> str:
    """A block tree (gateway.geo.block.BlockTree) is fused from sightings on both sides: the side
    of its first sighting; an alley's tree has its own."""
    side = getattr(tree, "side")
    if side in ("left", "right"):
        return str(side)
    members = getattr(tree, "members", ())
    return str(members[0].tree.side) if members else "left"


def mapped_trees(placed: Sequence[PlacedTree]) -> list[MappedTree]:
    """The trees on the map (a tree in a GNSS gap has no place, so it is left out). Names: 'row-index'
    for a block survey's trees (rows numbered by the survey), 'side-index' for an alley's."""
    out = []
    for p in placed:
        if not p.placed or p.lat_deg is None or p.lon_deg is None:
            continue
        t = p.tree
        row = getattr(t, "row", None)
        name = f"{row}-{t.index}" if row is not None else f"{t.side}-{t.index}"
        out.append(MappedTree(name, _side(t), None if row is None else str(row), float(p.lat_deg),
                              float(p.lon_deg), float(t.volume_m3), float(t.height_m),
                              tuple(float(v) for v in t.section_volumes_m3)))
    return out
