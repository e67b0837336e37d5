"""Where the cards are in an image: the yellow/blue paper against a plain background, each
card's four corners, and the card straightened and cropped to its own pixels."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

# OpenCV hue is 0-180: yellow paper about 20-40, a blue stain about 95-130.
PAPER_HUE = (15, 45)
STAIN_HUE = (90, 135)
MIN_SATURATION = 90          # of 255: white, grey and black backgrounds are below
MIN_VALUE = 35               # of 255: the darkest a stain gets on a scan
MIN_CARD_AREA_MM2 = 100.0    # smaller saturated patches are labels or dirt, not cards
MIN_CARD_AREA_FRACTION = 0.01
INSET_MM = 0.3               # the rim of the crop left out: it mixes the card's edge with the background


class CardProblem(ValueError):
    """A card that cannot be measured (cut off, wrong colours); the message says why and where."""


@dataclass(frozen=True)
class Found:
    corners: np.ndarray      # (4, 2) float: top-left, top-right, bottom-right, bottom-left, long side vertical
    problem: str | None      # why this card cannot be measured, or None


def card_mask(rgb: np.ndarray) -> np.ndarray:
    """Pixels that look like card (saturated yellow or blue) rather than a plain background."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    return ((hsv[..., 1] >= MIN_SATURATION) & (hsv[..., 2] >= MIN_VALUE)).astype(np.uint8)


def _order(quad: np.ndarray) -> np.ndarray:
    """Corners clockwise from the top-left, the first edge along the short side."""
    c = quad.mean(axis=0)
    ang = np.arctan2(quad[:, 1] - c[1], quad[:, 0] - c[0])
    q = quad[np.argsort(ang)]                       # clockwise in image coordinates (y down)
    q = np.roll(q, -int(np.argmin(q.sum(axis=1))), axis=0)
    if np.linalg.norm(q[1] - q[0]) > np.linalg.norm(q[3] - q[0]):
        q = np.roll(q, -1, axis=0)                  # long side vertical: start at the next corner
    return q.astype(np.float64)


def _quad(contour: np.ndarray) -> np.ndarray:
    hull = cv2.convexHull(contour)
    approx = cv2.approxPolyDP(hull, 0.02 * cv2.arcLength(hull, True), True).reshape(-1, 2)
    if len(approx) == 4:
        return approx.astype(np.float64)
    return cv2.boxPoints(cv2.minAreaRect(contour)).astype(np.float64)


def _colour_problem(rgb: np.ndarray, region: np.ndarray) -> str | None:
    hue = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)[..., 0][region > 0]
    paper = np.mean((hue >= PAPER_HUE[0]) & (hue <= PAPER_HUE[1]))
    stain = np.mean((hue >= STAIN_HUE[0]) & (hue <= STAIN_HUE[1]))
    if paper + stain < 0.9:
        return (f"wrong colours: only {100 * (paper + stain):.0f} % of the card is yellow paper or blue stain "
                f"(median hue {np.median(hue) * 2:.0f} deg); not a water-sensitive paper")
    if paper < 0.02:
        return "wrong colours: no yellow paper left (fully wet card, or not a water-sensitive paper)"
    return None


def find_cards(rgb: np.ndarray, px_per_mm: float | None) -> list[Found]:
    """Every card-sized saturated region, top to bottom then left to right."""
    h, w = rgb.shape[:2]
    mask = card_mask(rgb)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    min_area = MIN_CARD_AREA_MM2 * px_per_mm ** 2 if px_per_mm else MIN_CARD_AREA_FRACTION * h * w
    found = []
    for cnt in contours:
        if cv2.contourArea(cnt) < min_area:
            continue
        corners = _order(_quad(cnt))
        x, y, bw, bh = cv2.boundingRect(cnt)
        problem = None
        if x <= 1 or y <= 1 or x + bw >= w - 1 or y + bh >= h - 1:
            problem = (f"cut off: the card touches the image's edge near x={x}..{x + bw}, y={y}..{y + bh} px; "
                       f"scan it whole")
        else:
            region = np.zeros((h, w), np.uint8)
            cv2.drawContours(region, [cnt], -1, 1, thickness=-1)
            problem = _colour_problem(rgb, region)
        found.append(Found(corners, problem))
    found.sort(key=lambda f: (round(f.corners[:, 1].min() / max(h / 4, 1)), f.corners[:, 0].min()))
    return found


def side_lengths_px(corners: np.ndarray) -> tuple[float, float]:
    """Mean width (short side) and height (long side) of a card's quadrilateral, px."""
    tl, tr, br, bl = corners
    return (float(np.linalg.norm(tr - tl) + np.linalg.norm(br - bl)) / 2.0,
            float(np.linalg.norm(bl - tl) + np.linalg.norm(br - tr)) / 2.0)


def straighten(rgb: np.ndarray, corners: np.ndarray, width_px: int, height_px: int,
               inset_px: int) -> np.ndarray:
    """The card warped to an upright width_px x height_px rectangle, minus `inset_px` at every edge."""
    dst = np.array([[0, 0], [width_px, 0], [width_px, height_px], [0, height_px]], np.float32)
    m = cv2.getPerspectiveTransform(corners.astype(np.float32), dst)
    card = cv2.warpPerspective(rgb, m, (width_px, height_px), flags=cv2.INTER_LINEAR)
    return card[inset_px:height_px - inset_px, inset_px:width_px - inset_px]
