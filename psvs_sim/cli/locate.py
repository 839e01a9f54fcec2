"""``psvs-sim locate IMAGE.png [--config FILE]``: perception alone on one complex image.

Works on a simulated image (``psvs-sim render``) or a real PSVS's, given its
configuration (``PSVSConfig.save`` JSON; the paper's defaults otherwise). Prints JSON:
``status`` (found / partial / lost / ambiguous), the blobs with their view and LED
identity, the 3-D LED positions, ``T_cam_tob`` (4x4, metres) and ``pose_mm_deg``
(x, y, z mm; thx, thy, thz deg: the paper's state vector, as ``render --tob-pose``).
Exit status 0 when the target is found, 1 otherwise, 2 on a user error.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import cv2

from psvs_sim.errors import FileFormatError
from psvs_sim.fileio import to_json
from psvs_sim.optics import PSVSConfig
from psvs_sim.perception.detection import DetectorSettings
from psvs_sim.perception.pipeline import LedTracker
from psvs_sim.targets import LedTarget


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("image", help="complex image (PNG or any format OpenCV reads; 8 or 16 bit, gray or colour)")
    p.add_argument("--config", metavar="FILE", help="PSVS configuration JSON (default: the paper's PSVS, case 2)")
    p.add_argument("--target-base-mm", type=float, default=None, help="distance between the two base LEDs (default 60)")
    p.add_argument("--target-height-mm", type=float, default=None, help="distance from the base to the apex LED (default 50)")
    p.add_argument("--channel", default="red", choices=["red", "green", "blue", "max", "mean"],
                   help="colour channel searched for the LEDs in a colour image (default red)")


def read_image(path):
    """The image at ``path`` as a NumPy array in RGB(A) order, or a FileFormatError."""
    p = Path(path)
    if not p.is_file():
        raise FileFormatError(f"{p}: no such image file")
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FileFormatError(f"{p}: not an image OpenCV can read")
    if img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)
    return img


def run(args) -> int:
    config = PSVSConfig.load(args.config) if args.config else PSVSConfig()
    target = LedTarget()
    changes = {}
    if args.target_base_mm is not None:
        changes["base_m"] = args.target_base_mm / 1000.0
    if args.target_height_mm is not None:
        changes["height_m"] = args.target_height_mm / 1000.0
    if changes:
        target = dataclasses.replace(target, **changes)
    image = read_image(args.image)
    tracker = LedTracker(config, target, detector=DetectorSettings(channel=args.channel))
    res = tracker.process(image)
    out = {"image": str(args.image), "config": args.config or "default", **res.to_json_dict()}
    print(to_json(out), end="")
    return 0 if res.found else 1
