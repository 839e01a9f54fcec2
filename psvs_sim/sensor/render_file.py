"""The files of ``psvs-sim render``: ``complex.png``, ``left.png``, ``right.png`` and
``render.json`` (schema ``psvs_sim.render``, version 1).

``render.json`` holds what a third party needs to check the geometry:

* ``leds_px``: ``{"left": [[u, v] x 3], "right": [...]}``, the exact projection of the
  LEDs (``null`` where no ray exists), LED order 0 = apex, 1 = base LED at +y of the
  TOB frame, 2 = base LED at -y; ``leds_visible`` the same shape of booleans;
* ``tob_pose_cam``: the TOB pose in the camera frame, ``x_mm, y_mm, z_mm, thx_deg,
  thy_deg, thz_deg`` (R = Rz(thz) Ry(thy) Rx(thx));
* ``sensor``: ``config`` (every ``PSVSConfig`` field, SI units, readable by
  ``PSVSConfig.from_dict``), ``derived`` (intrinsics K, virtual optical centres, m, l,
  effective baseline, mirrors, eq. 5 distance) and ``rendered_right_pinhole`` (K and
  centre of the pinhole the right view was rendered with);
* ``led_target`` (its geometry), ``effects`` (the sensor effects, ``null`` fields off)
  and ``seed``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from psvs_sim.errors import FileFormatError
from psvs_sim.fileio import atomic_write_png, read_json_document, require, write_json_document
from psvs_sim.geometry import pose_to_state, state_to_pose
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.sensor.plate_pinhole import right_view_pinhole

SCHEMA = "psvs_sim.render"
SCHEMA_VERSION = 1
UNITS = {"leds_px": "px (u right, v down, pixel centres at integers)", "tob_pose_cam": "mm and deg",
         "sensor": "SI (m, rad); K in px"}
POSE_KEYS = ("x_mm", "y_mm", "z_mm", "thx_deg", "thy_deg", "thz_deg")
LED_ORDER = "0 apex, 1 base LED at +y of the TOB frame, 2 base LED at -y"


def write_render(out_dir, frame, config, T_cam_tob, led_target, effects, seed) -> Path:
    """Write the PNGs and ``render.json`` of a rendered frame (views and LEDs required)."""
    out = Path(out_dir)
    atomic_write_png(out / "complex.png", frame.image)
    atomic_write_png(out / "left.png", frame.left)
    atomic_write_png(out / "right.png", frame.right)
    K_r, c_r = right_view_pinhole(config)
    uv = frame.leds.uv
    leds = {view: [[None if not np.isfinite(x) else float(x) for x in p] for p in uv[i]] for i, view in enumerate(("left", "right"))}
    payload = {
        "led_order": LED_ORDER,
        "leds_px": leds,
        "leds_visible": {view: [bool(b) for b in frame.leds.visible[i]] for i, view in enumerate(("left", "right"))},
        "tob_pose_cam": dict(zip(POSE_KEYS, (float(x) for x in pose_to_state(T_cam_tob)))),
        "sensor": {"config": config.to_dict(), "derived": config.derived(),
                   "rendered_right_pinhole": {"K": K_r.tolist(), "centre_m": c_r.tolist()}},
        "led_target": led_target.to_dict(),
        "effects": effects.to_dict(),
        "seed": seed,
        "images": {"complex": "complex.png", "left": "left.png", "right": "right.png"},
    }
    return write_json_document(out / "render.json", SCHEMA, SCHEMA_VERSION, UNITS, payload)


def read_render(path) -> dict:
    """Read and validate ``render.json``; returns the document plus ``config`` (a
    PSVSConfig), ``T_cam_tob`` (4x4, m) and ``leds_uv`` ((2, 3, 2) array, NaN for null)."""
    doc = read_json_document(path, SCHEMA, (SCHEMA_VERSION,))
    where = str(path)
    pose = require(doc, "tob_pose_cam", where)
    try:
        state = [float(require(pose, k, f"{where}: tob_pose_cam")) for k in POSE_KEYS]
        T = state_to_pose(state)
        leds = require(doc, "leds_px", where)
        uv = np.array([[[np.nan if x is None else float(x) for x in p] for p in require(leds, v, f"{where}: leds_px")]
                       for v in ("left", "right")], dtype=float)
        if uv.shape != (2, 3, 2):
            raise FileFormatError(f"{where}: leds_px must hold 3 [u, v] pairs per view, got shape {uv.shape}")
        config = PSVSConfig.from_dict(require(require(doc, "sensor", where), "config", f"{where}: sensor"))
    except FileFormatError:
        raise
    except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: a JSON integer beyond any float
        raise FileFormatError(f"{where}: invalid render document: {exc}") from None
    return {**doc, "config": config, "T_cam_tob": T, "leds_uv": uv}
