"""``psvs-sim compile``: compile the per-frame kernels ahead, so that the first environment,
command or test run after an install (or an edit of a kernel module) starts at once.

The kernels compile lazily, each on its first call (:mod:`psvs_sim.jit`), and the first
process after an install pays for all it calls; this command calls them on the main paths
(Servo-v1 from the LED centroids and from rendered images, Replay-v1 with its planning, the
exact projection, the reconstruction, the batched pose fits), which writes them to the disk cache, and says how
many it compiled and how many the cache already held.
"""

from __future__ import annotations

import sys
import time

import gymnasium as gym
import numba
import numpy as np

from psvs_sim import jit
from psvs_sim.fileio import to_json
from psvs_sim.optics import PSVSConfig, project_exact, reconstruct
from psvs_sim.perception import pose
from psvs_sim.progress import Progress
from psvs_sim.targets import LedTarget


def add_arguments(p) -> None:
    p.add_argument("--no-image", action="store_true", help="skip the rendered-image path (no GL needed)")
    p.add_argument("--json", action="store_true", help="print JSON for machines")


def _episode_start(env_id: str, **kwargs) -> None:
    env = gym.make(env_id, **kwargs)
    try:
        env.reset(seed=0)
        for _ in range(3):
            env.step(np.zeros(env.action_space.shape, dtype=env.action_space.dtype))
    finally:
        env.close()


def _optics() -> None:
    config = PSVSConfig()
    points = np.array([[0.01, -0.02, 0.8], [0.03, 0.01, 0.9]])
    uv = project_exact(config, points).uv
    reconstruct(config, uv[0], uv[1])


def _pose_fits() -> None:
    target = LedTarget()
    m = pose.model_points(target)
    cov = np.tile(np.eye(3) * 1e-6, (3, 1, 1))
    pose.fit_pose_weighted(m, cov, target)
    pose.fit_pose(m, target)
    pose.chi2_lower_bound(m, cov, target)


def _kernel_signatures() -> tuple[int, int]:
    """(signatures compiled in this process, signatures loaded from the cache) of the package's
    kernels; a kernel loaded from the cache brings the kernels it calls with it, which are not
    counted again."""
    compiled = loaded = 0
    for name, module in list(sys.modules.items()):
        if not name.startswith("psvs_sim."):
            continue
        for value in vars(module).values():
            if isinstance(value, numba.core.registry.CPUDispatcher) and value.__module__ == name:
                loaded += sum(value.stats.cache_hits.values())
                compiled += sum(value.stats.cache_misses.values())
    return compiled, loaded


def run(args) -> int:
    stages = [("Servo-v1 from the LED centroids", lambda: _episode_start("psvs_sim/Servo-v1")),
              ("Replay-v1 and its planning", lambda: _episode_start("psvs_sim/Replay-v1")),
              ("the exact projection and reconstruction", _optics), ("the batched pose fits", _pose_fits)]
    if not args.no_image:
        stages.append(("Servo-v1 from rendered images", lambda: _episode_start("psvs_sim/Servo-v1", obs_mode="image")))
    t0 = time.perf_counter()
    skipped = []
    with Progress("compile", len(stages), unit="paths", enabled=not args.json) as bar:
        for label, stage in stages:
            try:
                stage()
            except Exception as exc:  # a machine without GL: the other paths are still compiled
                if label != "Servo-v1 from rendered images":
                    raise
                skipped.append(f"{label}: {type(exc).__name__}: {exc}")
            bar.update(text=label)
    compiled, loaded = _kernel_signatures()
    report = {"compiled": compiled, "loaded_from_cache": loaded, "seconds": round(time.perf_counter() - t0, 1),
              "cache_dir": str(jit.cache_dir()), "skipped": skipped}
    if args.json:
        print(to_json(report), end="")
    else:
        print(f"compile: {compiled} kernel signatures compiled, {loaded} loaded from the cache, "
              f"{report['seconds']} s; cache {report['cache_dir']}"
              + "".join(f"\ncompile: skipped {s}" for s in skipped))
    return 0
