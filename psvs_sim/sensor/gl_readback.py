"""Reading MuJoCo's offscreen colour buffer as RGBA, what ``mjr_readPixels`` reads as RGB.

Why not ``mjr_readPixels``: it asks OpenGL for ``GL_RGB``, which the buffer does not hold,
and Mesa converts it pixel by pixel (about 1.4 ms for a 1280 x 480 buffer on llvmpipe),
while ``GL_RGBA`` bytes are a copy of the buffer's rows (about 0.2 ms). The channels are
the same bytes (``tests/sensor/test_gl_readback.py`` reads both ways). The buffer is read
as ``mjr_readPixels`` reads it: with multisampling (the model's ``offsamples``), first
resolved into the context's resolve buffer; the offscreen buffer is left bound, as
``mjr_setBuffer(mjFB_OFFSCREEN)`` leaves it.

Imported only where a GL context exists (PyOpenGL, a dependency of ``mujoco``, picks its
platform when the context's backend has been loaded).
"""

from __future__ import annotations

import mujoco
import numpy as np
from OpenGL import GL

from psvs_sim.errors import InvalidInputError


def read_rgba(rect: mujoco.MjrRect, ctx: mujoco.MjrContext, out: np.ndarray) -> np.ndarray:
    """Fill ``out`` (H x W x 4 uint8, C-contiguous, bottom-up as OpenGL reads) with the
    colour of ``rect`` in the offscreen buffer of ``ctx``, the current context's."""
    if out.shape != (rect.height, rect.width, 4) or out.dtype != np.uint8 or not out.flags.c_contiguous:
        raise InvalidInputError(f"read_rgba needs a C-contiguous {rect.height} x {rect.width} x 4 uint8 array, "
                         f"got {out.dtype} {out.shape}")
    x0, y0, x1, y1 = rect.left, rect.bottom, rect.left + rect.width, rect.bottom + rect.height
    if ctx.offSamples:
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, ctx.offFBO)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, ctx.offFBO_r)
        GL.glBlitFramebuffer(x0, y0, x1, y1, x0, y0, x1, y1, GL.GL_COLOR_BUFFER_BIT, GL.GL_NEAREST)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, ctx.offFBO_r)
    else:
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, ctx.offFBO)
    GL.glReadBuffer(GL.GL_COLOR_ATTACHMENT0)
    GL.glReadPixels(x0, y0, rect.width, rect.height, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, out)
    GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, ctx.offFBO)
    return out
