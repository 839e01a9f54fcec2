"""Issue 18 on taught paths: outliers refused by name (defect 2), paths the arm lost refused
(8), short paths planned or refused clearly (3), size limit (9), contradictions (10)."""

import json
import os

import numpy as np
import pytest

from psvs_sim.errors import FileFormatError, UnreachableError
from psvs_sim.geometry import make_pose
from psvs_sim.pathfile import MAX_FILE_BYTES, TaughtPath, load_path, save_path
from psvs_sim.teach.replay_plan import plan_replay, tool_frames


def _line(T_goal, n=120, length=0.1, dt=0.07, noise_m=1e-4, seed=0):
    """The TOB along base x, cosine profile, with 0.1 mm of tremor-like noise (a taught path's)."""
    t = np.arange(n) * dt
    w = 0.5 * (1 - np.cos(np.pi * t / t[-1]))
    rng = np.random.default_rng(seed)
    poses = np.array([make_pose(T_goal[:3, :3], T_goal[:3, 3] + [length * wi, 0.0, 0.0] + rng.normal(0, noise_m, 3))
                      for wi in w])
    return TaughtPath.from_poses(t, poses, dt)


@pytest.mark.parametrize("column,offset,shown", [(0, 10000.0, r"9\d\d\d\.\d mm"), (5, 170.0, r"16\d\.\d deg")])
def test_a_single_outlier_is_refused_by_name(kin, goal, column, offset, shown):
    # defect 2: x_mm + 10 m or thz_deg + 170 on one sample replayed "successfully" (max error 9713 mm)
    q, T_fc, T_goal = goal
    taught = _line(T_goal)
    states = taught.states.copy()
    states[80, column] += offset
    with pytest.raises(UnreachableError, match=rf"^1 of 120 recorded samples are outliers[\s\S]*samples\[80\] "
                                               rf"\(t = 5\.600 s\): [\s\S]*{shown}") as err:
        plan_replay(TaughtPath(taught.t_s, states, 0.07), kin, *tool_frames("taught", T_fc), q)
    assert err.value.args[0].count("samples[") == 1  # the neighbours, dragged by it, are not blamed
    plan_replay(taught, kin, *tool_frames("taught", T_fc), q)  # the clean path plans (the noise is no outlier)


def test_two_outliers_are_both_named_worst_first(kin, goal):
    q, T_fc, T_goal = goal
    taught = _line(T_goal)
    states = taught.states.copy()
    states[50, 1] += 30.0
    states[100, 2] -= 8.0  # 8 mm: above the 5 mm limit
    with pytest.raises(UnreachableError, match=r"2 of 120[\s\S]*samples\[50\][\s\S]*samples\[100\]"):
        plan_replay(TaughtPath(taught.t_s, states, 0.07), kin, *tool_frames("taught", T_fc), q)


@pytest.mark.parametrize("n,speed,length_m,plans", [
    (2, 1.0, 0.001, False),  # 1 mm in 70 ms from a standstill: beyond the jerk limits
    (3, 2.0, 0.001, False),
    (5, 10.0, 0.0001, True),  # 2 replay samples: interpolated, within the limits
    (2, 0.1, 0.001, True),  # the same 2 samples slowed down: smoothed and planned
])
def test_short_paths_plan_or_say_why(kin, goal, n, speed, length_m, plans):
    # defect 3: SciPy's "x and y length must be at least 5" as a traceback
    q, T_fc, T_goal = goal
    taught = _line(T_goal, n=n, length=length_m, noise_m=0.0)
    if plans:
        plan = plan_replay(taught, kin, *tool_frames("taught", T_fc), q, speed=speed)
        assert plan.ratios["velocity"] <= 0.8 and plan.ratios["acceleration"] <= 1.0 and plan.ratios["jerk"] <= 1.0
    else:
        with pytest.raises(UnreachableError, match=r"times the joints' (jerk|acceleration|velocity) limit.*smaller --speed"):
            plan_replay(taught, kin, *tool_frames("taught", T_fc), q, speed=speed)


def test_teach_refuses_a_path_the_arm_lost():
    # defect 8: a path the servo could not follow was written with exit 0 and no warning
    from psvs_sim.teach.operator import OperatorParams
    from psvs_sim.teach.teach import MAX_LOST_FRACTION, run_teach, teach_setup

    # 1 m/s along the 150 mm circle: PBVS lags by v / lambda, far more than the field of view
    setup = teach_setup("circle", params=OperatorParams(speed_mps=1.0, start_hold_s=0.2, end_hold_s=0.2))
    try:
        with pytest.raises(UnreachableError, match=r"could not follow the path: the TOB was lost in \d+ of \d+ cycles "
                                                   r"\(\d+\.\d %, at most 5 % allowed\).*nothing written"):
            run_teach(setup, progress=False)
    finally:
        setup.servo.close()
    assert MAX_LOST_FRACTION == 0.05  # what the README promises


def _doc(tmp_path, taught):
    path = save_path(tmp_path / "p.json", taught)
    return path, json.loads(path.read_text())


def test_a_record_cycle_that_contradicts_the_samples_is_refused(tmp_path, goal):
    # defect 10: record_cycle_s 0.5 with samples 0.07 s apart was accepted
    path, doc = _doc(tmp_path, _line(goal[2], n=20))
    doc["record_cycle_s"] = 0.5
    path.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match=r"'record_cycle_s' = 0\.5 s contradicts the samples, which are 0\.07 s apart"):
        load_path(path)
    doc["record_cycle_s"] = 0.08  # within 25 %: a nominal cycle with jitter
    path.write_text(json.dumps(doc))
    assert load_path(path).record_cycle_s == 0.08


def test_path_files_above_the_size_limit_are_refused_unread(tmp_path):
    # defect 9: a 172 MB file was read for minutes in silence
    path = tmp_path / "huge.json"
    with open(path, "wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1)  # sparse: no disk used; a read would take its time
    with pytest.raises(FileFormatError, match=r"64 MB a path file may hold"):
        load_path(path)
    assert MAX_FILE_BYTES == 64 * 2**20 and os.path.getsize(path) == MAX_FILE_BYTES + 1
