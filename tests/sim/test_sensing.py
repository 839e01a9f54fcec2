import numpy as np

from psvs_sim.geometry import make_pose, rot_z, transform_points
from psvs_sim.sim.sensing import FastSensor, true_T_cam_tob
from psvs_sim.sim.servo import paradigm1_setup


def test_fast_sensor_leds_follow_the_arm_and_a_moved_tob():
    """The fast sensor's LED centres (world LEDs cached while the TOB stays) against the
    TOB pose in the camera frame, as the arm and then the TOB move."""
    s = paradigm1_setup("fast", noise=False)
    world = s.world
    sensor = FastSensor(world.config, world.target, np.random.default_rng(0), sigma_px=0.0)
    leds = world.target.led_positions()
    s.loop.reset(s.q0, s.T_world_tob, 0)
    for k, q in enumerate([s.q0, s.q0 + 0.02, s.q0 - 0.03]):
        if k == 2:  # the TOB moves: the cached world LEDs must not be reused
            world.set_tob_pose(make_pose(rot_z(0.1), [0.01, -0.02, 0.0]) @ s.T_world_tob)
        world.set_joint_state(q)
        expect = transform_points(true_T_cam_tob(world), leds)
        np.testing.assert_allclose(sensor.leds_cam(world), expect, atol=1e-12)
