"""Reading the offscreen buffer as RGBA gives the bytes ``mjr_readPixels`` gives as RGB."""

import mujoco
import numpy as np
import pytest
from mujoco.gl_context import GLContext

from psvs_sim.errors import InvalidInputError

_SCENE = """
<mujoco>
  <visual><global offwidth="320" offheight="200"/><quality offsamples="{samples}"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <camera name="eye" pos="0 -2 1" xyaxes="1 0 0 0 0.45 0.9"/>
    <geom type="plane" size="3 3 0.1" rgba="0.2 0.5 0.3 1"/>
    <geom type="sphere" pos="0.3 0 0.4" size="0.3" rgba="0.9 0.1 0.2 1"/>
    <geom type="box" pos="-0.5 0.3 0.3" euler="20 30 40" size="0.2 0.3 0.25" rgba="0.1 0.3 0.95 1"/>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("samples", [0, 4])  # 4: the multisampled buffer is resolved first
def test_rgba_channels_are_the_bytes_mjr_readpixels_reads(samples):
    model = mujoco.MjModel.from_xml_string(_SCENE.format(samples=samples))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    gl = GLContext(320, 200)
    gl.make_current()
    from psvs_sim.sensor.gl_readback import read_rgba

    ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50)
    try:
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
        assert ctx.offSamples == samples
        scn, cam = mujoco.MjvScene(model, maxgeom=100), mujoco.MjvCamera()
        cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, 0
        mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
        rect = mujoco.MjrRect(0, 0, 320, 200)
        for frame in range(2):  # the second render finds the buffers bound as the first left them
            mujoco.mjr_render(rect, scn, ctx)
            rgba = read_rgba(rect, ctx, np.zeros((200, 320, 4), np.uint8))
            rgb = np.zeros((200, 320, 3), np.uint8)
            mujoco.mjr_readPixels(rgb, None, rect, ctx)
            assert np.array_equal(rgba[..., :3], rgb), frame
            assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 50  # a picture, not a clear colour
            part = mujoco.MjrRect(40, 30, 100, 60)  # a viewport off the origin reads its own pixels
            assert np.array_equal(read_rgba(part, ctx, np.zeros((60, 100, 4), np.uint8))[..., :3], rgb[30:90, 40:140])
        with pytest.raises(InvalidInputError, match="200 x 320 x 4 uint8"):
            read_rgba(rect, ctx, np.zeros((200, 320, 3), np.uint8))
    finally:
        ctx.free()
        gl.free()
