"""The PSVS camera's exposure set for its LEDs.

A real LED is hundreds of times brighter than a lit surface (a 5 mm LED of about 1 cd
has a luminance near 5e4 cd/m^2, an office wall about 100 cd/m^2). A PSVS user sets the
exposure so that the LED cores stay below full scale, since only unsaturated spots give
sub-pixel centroids, and the lit scene then images nearly black. An 8-bit render cannot
hold both ranges, so the PSVS views of the servo are rendered from a copy of the model
whose lights, headlight, sky and horizon haze are dimmed by ``lit_scene_gain``, while emissive surfaces
(the LEDs, whose brightness ``target_models.LED_PEAK`` is given at this exposure) keep
theirs. At the default gain of 1/1000 (the LED-to-wall ratio above) the lit scene rounds
to 0 DN in a view: the lines and edges of the scene that one view lays over the other
view's LEDs in the complex image (eq. 1) no longer pull the centroids. Measured at the
paradigm-1 goal: at full light the floor's grid lines under one LED moved its centroid
by more than a pixel, at 1/100 still by up to 0.03 px.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.validation import positive

#: Brightness of the lit scene at the LED exposure, relative to the scene's own lighting.
LIT_SCENE_GAIN = 0.001


def led_exposure_model(model: mujoco.MjModel, lit_scene_gain: float = LIT_SCENE_GAIN) -> mujoco.MjModel:
    """A copy of ``model`` to render at the LED exposure: every light's ambient, diffuse and
    specular colour, the headlight's, the skybox texture and the haze colour times
    ``lit_scene_gain`` (in (0, 1])."""
    gain = positive(lit_scene_gain, "lit_scene_gain")
    if gain > 1.0:
        raise InvalidInputError(f"lit_scene_gain must lie in (0, 1], got {gain}")
    dimmed = copy.deepcopy(model)
    for name in ("light_ambient", "light_diffuse", "light_specular"):
        getattr(dimmed, name)[:] *= gain
    head = dimmed.vis.headlight
    for name in ("ambient", "diffuse", "specular"):
        setattr(head, name, np.asarray(getattr(head, name)) * gain)
    # The sky is drawn unlit, from its texture, and so is its horizon haze (vis.rgba.haze,
    # blended over the sky near the horizon): both are lit scene too.
    for t in np.flatnonzero(dimmed.tex_type == mujoco.mjtTexture.mjTEXTURE_SKYBOX):
        adr = dimmed.tex_adr[t]
        sky = dimmed.tex_data[adr:adr + dimmed.tex_width[t] * dimmed.tex_height[t] * dimmed.tex_nchannel[t]]
        sky[:] = np.round(sky * gain).astype(np.uint8)
    dimmed.vis.rgba.haze[:3] *= gain
    return dimmed
