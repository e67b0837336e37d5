"""Stains in the stain mask: the connected regions, their areas, and which of them is one
stain on its own (round, convex, clear of the card's edge) rather than stains run together."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

ROUNDNESS = 1.1      # a region larger than this times its inscribed disc is more than one stain
SOLIDITY = 0.90      # nor is a region that fills less than this share of its convex hull (a single disc: 0.92-0.95)
MIN_SOLIDITY_PX = 20  # below this size digital outlines are too coarse to judge convexity


@dataclass(frozen=True)
class Regions:
    areas_px: np.ndarray      # area of each region (px), from the stain share so blurred rims count
    single: np.ndarray        # bool: one stain on its own, clear of the edge (its size is its stain's)
    at_edge: np.ndarray       # bool: touches the crop's edge (cut off, size unknown)
    labels: np.ndarray        # (h, w) int32 region of each pixel, 0 = paper


def find_regions(mask: np.ndarray, alpha: np.ndarray) -> Regions:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    share = np.clip(alpha, 0.0, 1.0)
    # the rim below 0.5 belongs to the region it surrounds, so a blurred stain keeps its ink
    grown = cv2.dilate(labels.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int32)
    grown[labels > 0] = labels[labels > 0]
    areas = np.bincount(grown.ravel(), weights=share.ravel(), minlength=n)[1:]
    dist = cv2.distanceTransform(np.pad(mask.astype(np.uint8), 1), cv2.DIST_L2, 5)[1:-1, 1:-1]
    inscribed = np.zeros(n)
    np.maximum.at(inscribed, labels.ravel().astype(np.intp), dist.ravel())
    inscribed = inscribed[1:]
    px = stats[1:, cv2.CC_STAT_AREA].astype(float)
    h, w = mask.shape
    x, y = stats[1:, cv2.CC_STAT_LEFT], stats[1:, cv2.CC_STAT_TOP]
    bw, bh = stats[1:, cv2.CC_STAT_WIDTH], stats[1:, cv2.CC_STAT_HEIGHT]
    at_edge = (x == 0) | (y == 0) | (x + bw == w) | (y + bh == h)
    single = (px <= ROUNDNESS * np.pi * (inscribed + 0.5) ** 2) & ~at_edge
    for i in np.nonzero(single & (px >= MIN_SOLIDITY_PX))[0]:
        crop = (labels[y[i]:y[i] + bh[i], x[i]:x[i] + bw[i]] == i + 1).astype(np.uint8)
        cnts, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        hull = cv2.convexHull(max(cnts, key=cv2.contourArea))
        # the hull runs through boundary pixel centres: half a pixel of rim outside it (Pick's theorem)
        hull_px = cv2.contourArea(hull) + cv2.arcLength(hull, True) / 2.0 + 1.0
        if px[i] / hull_px < SOLIDITY:
            single[i] = False
    return Regions(areas, single, at_edge, labels)
