"""One evaluation episode: a controller spec, a scenario and a seed give one row of results.

:func:`run_episode` is a function of its arguments alone: the env is made through
``gym.make`` (and kept for the next episode of the same scenario in this process: a reset
with a seed restores everything an episode depends on, which a test checks), the controller
is built afresh from its spec, and the row (:data:`psvs_sim.evaluation.table.COLUMNS`) is the
same whichever process or machine runs it.

A controller that fails (its module does not import, it cannot be built for the env, it
raises, returns a wrong shape or a NaN) ends its episode with ``end_reason`` naming the
problem and ``detail`` its message; the run goes on.

A remote controller (``tcp://HOST:PORT``) plays the same episode through its port
(:mod:`psvs_sim.evaluation.ports`) instead of the controller loop; the row is measured the
same way, as of the last step the controller commanded (the port's brake after a
disconnect is no part of the episode). It is the one controller whose row is not a function
of the arguments alone: it is whatever the connected process commands.
"""

from __future__ import annotations

import math

import numpy as np

from psvs_sim.errors import ControllerError, PsvsSimError
from psvs_sim.evaluation.env_facts import servo_env_facts
from psvs_sim.evaluation.episode_envs import episode_env
from psvs_sim.evaluation.metrics import convergence_time, overshoot, path_length, time_without_tracking
from psvs_sim.evaluation.ports import NoControllerError, play
from psvs_sim.geometry import invert_pose

#: end_reason of an episode; the controller failures are ControllerError reasons.
END_REASONS = ("success", "lost", "timeout", "controller_import_failed", "controller_build_failed",
               "controller_raised", "controller_bad_shape", "controller_nonfinite", "controller_disconnected",
               "controller_timeout", "reset_failed")


def run_episode(spec, scenario, seed: int, max_episode_steps: int, about: dict | None = None) -> dict:
    """Run controller ``spec`` (a :class:`~psvs_sim.evaluation.controllers.ControllerSpec`) on
    ``scenario`` from ``seed`` for at most ``max_episode_steps``; returns the row's measured
    fields (:data:`psvs_sim.evaluation.table.MEASURED`). ``about`` (JSON values: the
    variation) is told to a remote controller with its episode."""
    if spec.kind == "unavailable":
        return _failed("controller_import_failed", spec.target)
    env = episode_env(scenario, spec.obs_mode, spec.action_mode, max_episode_steps)
    base = env.unwrapped
    world, loop = base.session.world, base.session.loop
    T_cam_tob_desired = servo_env_facts(env).T_cam_tob_desired

    def camera_error():
        """The camera's translation from its goal pose, in the goal's frame (m)."""
        return (T_cam_tob_desired @ invert_pose(world.T_world_tob) @ world.T_world_cam())[:3, 3]

    if spec.kind == "tcp":
        steps = play(spec, env, seed, about or {})
    else:
        try:
            controller = spec.build(env)
        except Exception as exc:  # a user's class or saved model may fail in any way while it is built
            return _failed("controller_build_failed", f"controller {spec.text!r} could not be built: "
                           f"{type(exc).__name__}: {exc}")
        steps = _controller_steps(env, controller, seed)
    try:
        info = next(steps)[4]
    except NoControllerError:  # no episode of this run can be played
        raise
    except PsvsSimError as exc:
        return _failed("reset_failed", str(exc))
    e, t, pos, rot, tracked = [camera_error()], [], [], [], []
    peaks = (loop.peak_velocity_ratio, loop.peak_acceleration_ratio, loop.frames_dropped)
    end_reason, detail = "timeout", ""
    try:
        for _, _, terminated, truncated, info in steps:
            e.append(camera_error())
            t.append(info["sim_time_s"])
            pos.append(info["true_position_error_mm"] / 1e3)
            rot.append(math.radians(info["true_orientation_error_deg"]))
            tracked.append(info["tracked"])
            peaks = (loop.peak_velocity_ratio, loop.peak_acceleration_ratio, loop.frames_dropped)
            if terminated or truncated:
                end_reason = "success" if info["is_success"] else "lost" if info["lost"] else "timeout"
    except ControllerError as exc:
        end_reason, detail = exc.reason, str(exc)
    e = np.array(e)
    start_distance = float(np.linalg.norm(e[0]))
    length = path_length(e)
    row = {
        "success": int(end_reason == "success"),
        "end_reason": end_reason,
        "steps": len(t),
        "sim_time_s": t[-1] if t else 0.0,
        "convergence_time_s": convergence_time(t, pos, rot, base.success_tol_m, base.success_tol_rad) if t
        else math.nan,
        "final_position_error_mm": info["true_position_error_mm"],
        "final_orientation_error_deg": info["true_orientation_error_deg"],
        "start_distance_mm": start_distance * 1e3,
        "overshoot_mm": overshoot(e) * 1e3,
        "path_length_mm": length * 1e3,
        "path_ratio": length / start_distance if start_distance > 0 else math.nan,
        "peak_velocity_ratio": peaks[0],
        "peak_acceleration_ratio": peaks[1],
        "frames_dropped": int(peaks[2]),
        "detail": detail,
    }
    total, longest = time_without_tracking(tracked, loop.timing.control_dt) if t else (0.0, 0.0)
    row.update(time_without_tracking_s=total, longest_without_tracking_s=longest)
    return row


def _controller_steps(env, controller, seed: int):
    """An in-process controller's episode, as ``ControllerPort.play`` gives a remote one's:
    ``(obs, reward, terminated, truncated, info)`` after the reset and after every step."""
    obs, info = env.reset(seed=seed)
    yield obs, None, False, False, info
    controller.reset(info)
    while True:
        obs, reward, terminated, truncated, info = env.step(controller.act(obs))
        yield obs, reward, terminated, truncated, info
        if terminated or truncated:
            return


def _failed(reason: str, detail: str) -> dict:
    """The row of an episode that never started."""
    nan = math.nan
    return {"success": 0, "end_reason": reason, "steps": 0, "sim_time_s": 0.0, "convergence_time_s": nan,
            "final_position_error_mm": nan, "final_orientation_error_deg": nan, "start_distance_mm": nan,
            "overshoot_mm": nan, "path_length_mm": nan, "path_ratio": nan, "peak_velocity_ratio": nan,
            "peak_acceleration_ratio": nan, "frames_dropped": 0, "detail": detail,
            "time_without_tracking_s": 0.0, "longest_without_tracking_s": 0.0}
