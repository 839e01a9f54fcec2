"""``psvs-sim render``: one complex image of the LED target on the robot-free bench scene,
with the two views and the ground truth (``render.json``, see
``psvs_sim.sensor.render_file``)."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, state_to_pose
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.sensor.bench_scene import BenchScene
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sensor.ground_truth import drawn_leds
from psvs_sim.sensor.render_file import write_render
from psvs_sim.validation import int_in_range

DEFAULT_DISTANCE_MM = 550.0  # the paper's servo goal d_des


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--distance", type=float, metavar="MM",
                       help=f"TOB on the optical axis facing the camera at this distance (default {DEFAULT_DISTANCE_MM:g} mm)")
    where.add_argument("--tob-pose", metavar="X,Y,Z,THX,THY,THZ",
                       help="TOB pose in the camera frame: mm and degrees, R = Rz(thz) Ry(thy) Rx(thx)")
    p.add_argument("--case", type=int, choices=(1, 2), help="construction case (overrides the configuration's)")
    p.add_argument("--config", metavar="FILE", help="PSVS configuration file (psvs_sim.psvs_config JSON)")
    p.add_argument("--save-config", metavar="FILE", help="also write the configuration used to FILE")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=True,
                   help="apply the default sensor noise (default: on)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    p.add_argument("--rgb", action="store_true", help="colour images instead of the monochrome camera's grayscale")


def parse_pose(text: str):
    """``X,Y,Z,THX,THY,THZ`` (mm, deg) as a 4x4 pose in metres."""
    parts = [s.strip() for s in str(text).split(",")]
    if len(parts) != 6:
        raise InvalidInputError(f"--tob-pose must be 6 comma-separated numbers X,Y,Z,THX,THY,THZ (mm, deg), got {text!r}")
    try:
        values = [float(s) for s in parts]
    except ValueError:
        raise InvalidInputError(f"--tob-pose must be 6 comma-separated numbers X,Y,Z,THX,THY,THZ (mm, deg), got {text!r}") from None
    return state_to_pose(values)


def tob_pose(args, config):
    """The TOB pose in the camera frame from --tob-pose or --distance, checked in front of the PSVS."""
    if args.tob_pose is not None:
        T = parse_pose(args.tob_pose)
    else:
        d = DEFAULT_DISTANCE_MM if args.distance is None else args.distance
        if not d == d or d in (float("inf"), float("-inf")):
            raise InvalidInputError(f"--distance must be a finite number of mm, got {d}")
        T = make_pose(t=[0.0, 0.0, d / 1000.0])
    front = config.housing_front_m
    if T[2, 3] <= front:
        raise InvalidInputError(
            f"the TOB must lie in front of the PSVS housing (z > {front * 1000:.1f} mm in the camera frame), got z = {T[2, 3] * 1000:g} mm"
        )
    return T


def run(args) -> int:
    out = args.outputs.folder("--out", args.out, ("complex.png", "left.png", "right.png", "render.json"))
    save_config = args.outputs.file("--save-config", args.save_config) if args.save_config else None
    seed = int_in_range(args.seed, "--seed", 0, 2**63 - 1)
    config = PSVSConfig.load(args.config) if args.config else PSVSConfig()
    if args.case is not None:
        config = config.replace(case=args.case)
    T = tob_pose(args, config)
    effects = SensorEffects() if args.noise else SensorEffects.noiseless()
    scene = BenchScene(config)
    far = float(scene.model.vis.map.zfar * scene.model.stat.extent)
    distance = math.hypot(*T[:3, 3])  # hypot: no overflow on the way for absurd values
    if distance > far:
        raise InvalidInputError(f"the TOB at {distance * 1000:.4g} mm lies beyond the renderer's far clipping "
                                f"plane ({far * 1000:g} mm): nothing there is drawn")
    scene.place("tob", T)
    with ComplexCamera(scene.model, config, effects=effects, rgb=args.rgb, rng=seed) as cam:
        frame = cam.render(scene.data, views=True, tob="tob", target=scene.led_target)
    # render.json's visibility follows what is drawn (facing, size on the sensor, occlusion)
    frame = dataclasses.replace(frame, leds=drawn_leds(frame, config, T, scene.led_target))
    write_render(out, frame, config, T, scene.led_target, effects, seed)
    if save_config:
        config.save(save_config)
    hidden = [f"{view} LED {i}" for v, view in enumerate(("left", "right")) for i in range(3) if not frame.leds.visible[v, i]]
    if hidden:
        print(f"render: warning: not visible: {', '.join(hidden)}", file=sys.stderr)
    print(f"render: wrote {args.out}/complex.png, left.png, right.png, render.json", file=sys.stderr)
    return 0
