import pytest

PAPER_FINAL_STATE = [125.000, 1126.500, 121.375, 162.971, 1.293, 0.405]


@pytest.fixture(scope="session")
def kin():
    from psvs_sim.robot import Kinematics

    return Kinematics("puma761")


@pytest.fixture(scope="session")
def goal(kin):
    """(q at the paper's final state, T_flange_cam, TOB pose at the servo goal)."""
    from psvs_sim.geometry import make_pose, state_to_pose
    from psvs_sim.optics import PSVSConfig
    from psvs_sim.robot import solve_ik

    T = state_to_pose(PAPER_FINAL_STATE)
    q = solve_ik(kin, T, "flange", restarts=40, seed=0).q
    T_fc = PSVSConfig().T_flange_cam
    return q, T_fc, T @ T_fc @ make_pose(t=[0.0, 0.0, 0.55])
