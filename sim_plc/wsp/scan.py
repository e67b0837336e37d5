"""Cards as a flatbed scanner or a phone camera sees them: on a plain background, slightly
rotated (or in perspective), blurred, unevenly lit, with sensor noise and JPEG compression.
Each card's corners in the image are kept with its truth."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from sim_plc.wsp.card import Card, CardError, CardTruth


@dataclass(frozen=True)
class Degradation:
    blur_px: float = 0.7             # Gaussian blur SD of the optics (px)
    noise_dn: float = 2.5            # sensor noise SD (digital numbers of 255)
    light_gradient: float = 0.10     # illumination falls by this share from one corner to the other
    light_vignette: float = 0.05     # and by this share from the centre to the corners
    jpeg_quality: int | None = None  # None: lossless; else the JPEG quality the image went through
    max_rotation_deg: float = 4.0    # each card is laid down rotated by up to this
    perspective: float = 0.0         # phone photo: corners moved inwards by up to this share of the size

    def validate(self) -> None:
        for name in ("blur_px", "noise_dn", "light_gradient", "light_vignette", "max_rotation_deg", "perspective"):
            if getattr(self, name) < 0:
                raise CardError(f"degradation {name} = {getattr(self, name)}: must be >= 0")
        if self.jpeg_quality is not None and not 1 <= self.jpeg_quality <= 100:
            raise CardError(f"degradation jpeg_quality = {self.jpeg_quality}: must be 1..100")


SCANNER = Degradation()
PHONE = Degradation(blur_px=0.9, noise_dn=4.0, light_gradient=0.18, light_vignette=0.10, jpeg_quality=90,
                    max_rotation_deg=8.0, perspective=0.03)


@dataclass(frozen=True)
class ScanTruth:
    dpi: float | None                 # written into the file; None for a phone photo
    cards: list[CardTruth]
    corners_px: list[np.ndarray] = field(default_factory=list)  # per card (4, 2): top-left, top-right,
                                                                 # bottom-right, bottom-left


def compose(cards: list[Card], rng: np.random.Generator, degradation: Degradation = SCANNER, *,
            background_rgb: tuple[int, int, int] = (244, 244, 242), margin_mm: float = 12.0,
            dpi_in_file: bool = True) -> tuple[np.ndarray, ScanTruth]:
    """Lay `cards` side by side on a background and degrade the image; returns RGB uint8 and truth."""
    if not cards:
        raise CardError("compose: no cards")
    degradation.validate()
    dpi = cards[0].truth.dpi
    px_mm = dpi / 25.4
    margin = int(round(margin_mm * px_mm))
    hs = [c.rgb.shape[0] for c in cards]
    ws = [c.rgb.shape[1] for c in cards]
    canvas_h = max(hs) + 2 * margin
    canvas_w = sum(ws) + margin * (len(cards) + 1)
    img = np.empty((canvas_h, canvas_w, 3), np.float32)
    img[:] = background_rgb
    corners_all = []
    x0 = margin
    for card, h, w in zip(cards, hs, ws):
        src = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float32)
        angle = math.radians(rng.uniform(-degradation.max_rotation_deg, degradation.max_rotation_deg))
        c, s = math.cos(angle), math.sin(angle)
        centre = np.array([x0 + w / 2.0, margin + h / 2.0])
        rel = src - np.array([w / 2.0, h / 2.0])
        dst = rel @ np.array([[c, s], [-s, c]]) + centre
        if degradation.perspective > 0:
            jitter = rng.uniform(0.0, degradation.perspective, (4, 1)) * np.array([w, h])
            dst = dst - np.sign(rel) * jitter
        m = cv2.getPerspectiveTransform(src, dst.astype(np.float32))
        # warped into the card's bounding box only (bilinear reaches a pixel beyond): the rest stays as it is
        bx0, by0 = np.maximum(np.floor(dst.min(axis=0)).astype(int) - 2, 0)
        bx1, by1 = np.minimum(np.ceil(dst.max(axis=0)).astype(int) + 3, (canvas_w, canvas_h))
        m = np.array([[1, 0, -bx0], [0, 1, -by0], [0, 0, 1]], float) @ m
        size = (int(bx1 - bx0), int(by1 - by0))
        warped = cv2.warpPerspective(card.rgb.astype(np.float32), m, size, flags=cv2.INTER_LINEAR)
        cover = cv2.warpPerspective(np.ones((h, w), np.float32), m, size, flags=cv2.INTER_LINEAR)[..., None]
        box = img[by0:by1, bx0:bx1]
        box[:] = box * (1.0 - cover) + warped * cover
        corners_all.append(dst)
        x0 += w + margin
    yy, xx = np.mgrid[0:canvas_h, 0:canvas_w].astype(np.float32)
    u, v = xx / canvas_w, yy / canvas_h
    light = (1.0 - degradation.light_gradient * (u + v) / 2.0
             - degradation.light_vignette * ((u - 0.5) ** 2 + (v - 0.5) ** 2) * 2.0)
    img *= light[..., None]
    if degradation.blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), degradation.blur_px)
    img += rng.normal(0.0, degradation.noise_dn, img.shape).astype(np.float32)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if degradation.jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, degradation.jpeg_quality])
        out = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1].copy()
    return out, ScanTruth(dpi if dpi_in_file else None, [c.truth for c in cards], corners_all)


def write_image(path: Path, rgb: np.ndarray, dpi: float | None) -> None:
    """PNG, JPEG or TIFF by the suffix, with the dpi in the file when it is known."""
    kw = {"dpi": (dpi, dpi)} if dpi else {}
    suffix = path.suffix.lower()
    im = Image.fromarray(rgb)
    if suffix in (".jpg", ".jpeg"):
        im.save(path, quality=95, **kw)
    elif suffix in (".tif", ".tiff"):
        im.save(path, compression="tiff_lzw", **kw)
    elif suffix == ".png":
        im.save(path, compress_level=1, **kw)   # lossless all the same; the default level takes seconds per scan
    else:
        raise CardError(f"{path}: unknown image type {suffix!r} (use .png, .jpg or .tif)")
