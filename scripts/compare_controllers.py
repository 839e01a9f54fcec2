"""Controllers side by side on the same seeded Servo-v1 episodes (until ``psvs-sim evaluate``).

Each spec (``psvs_sim.evaluation.controllers``) runs the episodes of seeds 0..N-1 (random
starts; ``--paper``: the paper's initial state, one episode). Printed per controller:
successes, median and slowest steps of the successes, median and p90 convergence time,
median final error, and the camera's path length over its initial distance from the
goal, and its overshoot along the approach (``psvs_sim.evaluation.metrics``).

    python scripts/compare_controllers.py [--seeds 30] [--paper] pbvs pbvs-adaptive ibvs ibvs:interaction=mean
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import psvs_sim  # noqa: E402,F401  (registers the envs)
from psvs_sim.evaluation.controllers import parse_controller_spec  # noqa: E402
from psvs_sim.evaluation.env_facts import servo_env_facts  # noqa: E402
from psvs_sim.evaluation.metrics import (convergence_quantiles, convergence_time, overshoot,  # noqa: E402
                                         path_length)
from psvs_sim.geometry import invert_pose  # noqa: E402


def episode(env, controller, seed, options):
    """Per-step camera error vectors c*t_c (m), errors (m, rad) and times of one episode."""
    base = env.unwrapped
    T_cam_tob_desired = servo_env_facts(env).T_cam_tob_desired

    def camera_error():
        world = base._world
        T_goal_world = T_cam_tob_desired @ invert_pose(world.T_world_tob)
        return (T_goal_world @ world.T_world_cam())[:3, 3]

    obs, info = env.reset(seed=seed, options=options)
    controller.reset(info)
    e, err, t = [camera_error()], [], []
    while True:
        obs, _, terminated, truncated, info = env.step(controller.act(obs))
        e.append(camera_error())
        err.append((info["true_position_error_mm"] / 1e3, np.radians(info["true_orientation_error_deg"])))
        t.append(info["sim_time_s"])
        if terminated or truncated:
            return info["is_success"], np.array(e), np.array(err), np.array(t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("specs", nargs="+")
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--paper", action="store_true", help="one episode from the paper's initial state")
    args = ap.parse_args()
    specs = [parse_controller_spec(s) for s in args.specs]  # every spec checked before any episode
    runs = [(0, {"initial_state": "paper"})] if args.paper else [(s, None) for s in range(args.seeds)]
    for spec in specs:
        env = gym.make("psvs_sim/Servo-v1", obs_mode=spec.obs_mode)
        base = env.unwrapped
        controller = spec.build(env)
        rows = []
        for seed, options in runs:
            ok, e, err, t = episode(env, controller, seed, options)
            tc = convergence_time(t, err[:, 0], err[:, 1], base.success_tol_m, base.success_tol_rad)
            rows.append((ok, len(t), tc, err[-1, 0], path_length(e) / np.linalg.norm(e[0]), overshoot(e)))
        ok = [r for r in rows if r[0]]
        med, p90 = convergence_quantiles([r[2] for r in rows])
        steps = [r[1] for r in ok] or [np.nan]
        print(f"{spec.name}: success {len(ok)}/{len(rows)}, steps median {np.median(steps):.1f} max {max(steps)}, "
              f"convergence median {med:.2f} s p90 {p90:.2f} s, final error median "
              f"{np.median([r[3] for r in rows]) * 1e3:.3f} mm, path / distance median "
              f"{np.median([r[4] for r in rows]):.3f} max {max(r[4] for r in rows):.3f}, overshoot max "
              f"{max(r[5] for r in rows) * 1e3:.2f} mm", flush=True)
        env.close()


if __name__ == "__main__":
    main()
