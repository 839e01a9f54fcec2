"""Rendered LED centroids near the paradigm-1 goal, and the servo error they imply.

For TOB poses around the goal (offsets up to --dpos-mm and --drot-deg), the complex image
of the servo's world is rendered as the image-mode servo renders it (LED exposure:
``psvs_sim.sensor.exposure``) and perceived by ``LedTracker``. Printed per view: the
centroid error against the pinhole the renderer draws (``psvs_rig.view_pinhole``: the
rendering error) and against the exact projection (``ground_truth.led_pixels``); and the
flange error at which PBVS would come to rest on that estimate (PBVS stops where the
ESTIMATED error is zero: with T_cam_tob_est = T_true E, at rest T_true = T_goal E^-1).

    python scripts/led_centroid_accuracy.py [--poses 40] [--noise] [--lit-scene-gain 1]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from psvs_sim.geometry import invert_pose, state_to_pose, transform_points  # noqa: E402
from psvs_sim.perception.pipeline import LedTracker  # noqa: E402
from psvs_sim.robot import solve_ik  # noqa: E402
from psvs_sim.sensor.complex_camera import ComplexCamera  # noqa: E402
from psvs_sim.sensor.effects import SensorEffects  # noqa: E402
from psvs_sim.sensor.exposure import LIT_SCENE_GAIN, led_exposure_model  # noqa: E402
from psvs_sim.sensor.ground_truth import led_pixels  # noqa: E402
from psvs_sim.sensor.plate_pinhole import project  # noqa: E402
from psvs_sim.sensor.psvs_rig import view_pinhole  # noqa: E402
from psvs_sim.geometry import pose_error  # noqa: E402
from psvs_sim.sim.servo import T_CAM_TOB_DESIRED, paradigm1_setup  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--poses", type=int, default=40)
    ap.add_argument("--noise", action="store_true", help="the default sensor noise (else noise-free)")
    ap.add_argument("--lit-scene-gain", type=float, default=LIT_SCENE_GAIN)
    ap.add_argument("--dpos-mm", type=float, default=3.0)
    ap.add_argument("--drot-deg", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()

    setup = paradigm1_setup("image", noise=a.noise)
    world, cfg = setup.world, setup.world.config
    world.set_joint_state(solve_ik(setup.kin, setup.T_world_flange_goal).q)
    effects = SensorEffects() if a.noise else SensorEffects.noiseless()
    cam = ComplexCamera(led_exposure_model(world.model, a.lit_scene_gain), cfg, effects=effects, rng=a.seed)
    tracker = LedTracker(cfg, world.target)
    drawn = [view_pinhole(cfg, v) for v in ("left", "right")]
    T_tob_flange_goal = invert_pose(T_CAM_TOB_DESIRED) @ invert_pose(cfg.T_flange_cam)
    rng = np.random.default_rng(a.seed)
    err_drawn, err_exact, rest = [], [], []
    for i in range(a.poses):
        dp, dr = rng.uniform(-1, 1, 3) * a.dpos_mm, rng.uniform(-1, 1, 3) * a.drot_deg
        if i == 0:
            dp, dr = np.zeros(3), np.zeros(3)  # the goal itself
        world.set_tob_pose(world.T_world_cam() @ state_to_pose([dp[0], dp[1], 550 + dp[2], *dr]))
        mujoco.mj_forward(world.model, world.data)
        T_true = invert_pose(world.T_world_cam()) @ world.T_world_tob
        res = tracker.process(cam.render(world.data).image)
        if not res.found:
            print(f"pose {i}: {res.status} ({res.reason})")
            continue
        leds = transform_points(T_true, world.target.led_positions())
        got = np.array([res.uv_left, res.uv_right])
        err_drawn.append(got - np.array([project(K, T[:3, 3], leds) for K, T in drawn]))
        err_exact.append(got - led_pixels(cfg, T_true, world.target).uv)
        E = invert_pose(T_true) @ res.T_cam_tob
        p, r = pose_error(E @ T_tob_flange_goal, T_tob_flange_goal)
        rest.append((p * 1e3, np.degrees(r)))
    for name, e in (("vs the drawn pinhole", err_drawn), ("vs the exact projection", err_exact)):
        n = np.linalg.norm(np.array(e), axis=-1)  # (poses, view, LED)
        print(f"centroid error {name}: left rms {np.sqrt((n[:, 0] ** 2).mean()):.4f} max {n[:, 0].max():.4f} px, "
              f"right rms {np.sqrt((n[:, 1] ** 2).mean()):.4f} max {n[:, 1].max():.4f} px")
    rest = np.array(rest)
    print(f"servo at rest on these estimates: at the goal {rest[0, 0]:.3f} mm {rest[0, 1]:.4f} deg; over {len(rest)} poses "
          f"median {np.median(rest[:, 0]):.3f} mm {np.median(rest[:, 1]):.4f} deg, max {rest[:, 0].max():.3f} mm "
          f"{rest[:, 1].max():.4f} deg")
    cam.close()


if __name__ == "__main__":
    main()
