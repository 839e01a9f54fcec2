#!/usr/bin/env python3
"""Write the bundled scenarios (``psvs_sim/scenario/bundled/*.json``) from the definitions below.

    python scripts/generate_scenarios.py          # (re)write the files
    python scripts/generate_scenarios.py --check  # exit 1 if a committed file differs

Each scenario is paradigm 1 (the paper's Section VI-E: PUMA 761, the default PSVS aimed at
the paper's initial state, the TOB 550 mm ahead of the camera at the paper's final state)
with the changes listed in ``VARIANTS``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from psvs_sim.fileio import to_json
from psvs_sim.optics import PSVSConfig
from psvs_sim.scenario.model import SCHEMA, SCHEMA_VERSION, UNITS, Scenario
from psvs_sim.targets import LedTarget

OUT = Path(__file__).resolve().parent.parent / "psvs_sim" / "scenario" / "bundled"
PAPER_INITIAL_STATE = [25.125, 1050.125, 299.875, 160.005, 0.003, 9.992]
PAPER_FINAL_STATE = [125.000, 1126.500, 121.375, 162.971, 1.293, 0.405]
RANDOM_START = {"kind": "random", "translation_mm": [80.0, 80.0, 120.0], "rotation_deg": 8.0,
                "min_manipulability": 0.2, "view_margin_px": 30.0, "joint_margin_rad": 0.05}

#: Paradigm 1's goal is out of the PUMA 560's reach (its wrist stops at +-100 deg): its scenarios
#: servo to the same orientation 500 mm nearer the base, with the TOB beside the table (on the
#: floor side, clear of the table top that would hide it from the rendered sensor), the camera
#: aimed from a start 100/80/180 mm away; the 560's smaller arm is less manipulable there
#: (0.11 at the goal against the 761's 0.30), so its random starts accept 0.06.
PUMA560 = {
    "robot": "puma560",
    "goal": {"flange_state_mm_deg": [500.0, 350.0, 121.0, 162.971, 1.293, 0.405]},
    "hand_eye": {"kind": "aimed", "aim_state_mm_deg": [400.0, 270.0, 301.0, 160.005, 0.003, 9.992]},
    "start": {**RANDOM_START, "min_manipulability": 0.06},
}

PARADIGM1 = {
    "name": "paradigm1",
    "description": "The paper's paradigm 1 (Section VI-E, Figs. 14-16): PBVS of the PUMA 761 from the paper's "
                   "initial state to its final state, TOB 550 mm along the camera axis at the goal.",
    "robot": "puma761",
    "psvs": PSVSConfig().to_dict(),
    "hand_eye": {"kind": "aimed", "aim_state_mm_deg": PAPER_INITIAL_STATE},
    "target": LedTarget().to_dict(),
    "goal": {"flange_state_mm_deg": PAPER_FINAL_STATE, "T_cam_tob_mm_deg": [0.0, 0.0, 550.0, 0.0, 0.0, 0.0]},
    "start": {"kind": "state", "flange_state_mm_deg": PAPER_INITIAL_STATE},
    "timing": {"physics_dt_s": 0.002, "camera_rate_hz": 60.0, "latency_s": 1.0 / 60.0, "latency_jitter_s": 0.0,
               "control_dt_s": 0.028},
    "sensor": {"mode": "fast", "noise": True, "centroid_sigma_px": 0.01, "observation_image_size_px": None},
    "disturbances": {"frame_dropout_probability": 0.0, "occlusions": [], "target_motion": {"kind": "none"}},
    "belief": {"baseline_error_mm": 0.0, "focal_length_error_pct": 0.0, "principal_point_error_px": [0.0, 0.0],
               "hand_eye_error_mm_deg": [0.0] * 6, "psvs_calibration": None},
}

VARIANTS = {
    "paradigm1": {},
    "paradigm1_random": {
        "description": "Paradigm 1 with a random start: the camera displaced from its goal pose by up to "
                       "80/80/120 mm and 8 deg per axis (the Servo environment's default).",
        "start": RANDOM_START},
    "paradigm2": {
        "description": "The paper's paradigm 2 (teaching by showing, Fig. 17): the arm at the goal, an operator "
                       "drives the TOB along the trapezium piece's edges, 70 ms control and recording cycle.",
        "start": {"kind": "goal"}, "timing": {"control_dt_s": 0.070},
        "disturbances": {"target_motion": {"kind": "operator", "shape": "trapezium"}}},
    "puma560": {
        "description": "Servoing the PUMA 560 (Corke's model, +-100 deg wrist) to paradigm 1's goal orientation "
                       "within its reach, random start.", **PUMA560},
    "latency100ms": {
        "description": "Paradigm 1 with a random start and 100 ms between exposure and the frame's arrival.",
        "start": RANDOM_START, "timing": {"latency_s": 0.1}},
    "dropout20": {
        "description": "Paradigm 1 with a random start; 20 % of the camera frames never arrive.",
        "start": RANDOM_START, "disturbances": {"frame_dropout_probability": 0.2}},
    "latency100_dropout20": {
        "description": "Paradigm 1 with a random start, 100 ms latency and 20 % of the frames lost (residual learning's bench).",
        "start": RANDOM_START, "timing": {"latency_s": 0.1}, "disturbances": {"frame_dropout_probability": 0.2}},
    "occluded_apex": {
        "description": "Paradigm 1 with a random start; the apex LED hidden from both views from 1.0 to 1.5 s.",
        "start": RANDOM_START,
        "disturbances": {"occlusions": [{"led": 0, "view": "both", "start_s": 1.0, "end_s": 1.5}]}},
    "moving_target": {
        "description": "Paradigm 1 with a random start; the TOB drifts at 5 mm/s along the base x axis.",
        "start": RANDOM_START,
        "disturbances": {"target_motion": {"kind": "constant_velocity", "velocity_mm_s": [5.0, 0.0, 0.0],
                                           "angular_velocity_deg_s": [0.0, 0.0, 0.0]}}},
    "miscalibrated": {
        "description": "Paradigm 1 with a random start; the controller believes a baseline 1 mm (1 %) long, a "
                       "focal length 0.5 % long, a principal point off by (2, -1) px and a hand-eye transform "
                       "off by 0.5 mm and 0.2 deg per axis; the world keeps the truth.",
        "start": RANDOM_START,
        "belief": {"baseline_error_mm": 1.0, "focal_length_error_pct": 0.5, "principal_point_error_px": [2.0, -1.0],
                   "hand_eye_error_mm_deg": [0.5, -0.5, 0.5, 0.2, -0.2, 0.2]}},
    "paradigm1_built": {
        "description": "Paradigm 1 with a PSVS as built (PSVSConfig.realistic(): tilted and displaced mirrors, lens "
                       "distortion, a tilted sensor) that perception measures with its drawing (the paper's "
                       "equations); set belief.psvs_calibration to a calibration of it (psvs-sim accuracy --psvs "
                       "realistic writes one) to servo with the calibrated model.",
        "psvs": PSVSConfig.realistic().to_dict()},
    "puma560_b120_latency100_dropout10": {
        "description": "A harder bench: PUMA 560, a 120 mm baseline, 100 ms latency, 10 % dropped frames, random start.",
        **PUMA560, "psvs": {"baseline_m": 0.120},
        "timing": {"latency_s": 0.1}, "disturbances": {"frame_dropout_probability": 0.1}},
}


def build(name: str) -> str:
    from psvs_sim.scenario.fields import merge

    record = merge(PARADIGM1, {"name": name, **VARIANTS[name]}, "scenario")
    scenario = Scenario.from_dict(record)  # validated as any file would be
    doc = {"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "units": UNITS, "scenario": scenario.to_dict()}
    return to_json(doc)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the files on disk, write nothing")
    args = ap.parse_args()
    stale = []
    for name in VARIANTS:
        path, text = OUT / f"{name}.json", build(name)
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(path)
        else:
            OUT.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    for path in stale:
        print(f"stale: {path}", file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
