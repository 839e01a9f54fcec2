"""The two ways the simulated PSVS sees the TOB, both ending in the same perception code.

* :class:`ImageSensor` (full fidelity): the complex image rendered by
  :class:`psvs_sim.sensor.complex_camera.ComplexCamera` (with its sensor effects), then
  :class:`psvs_sim.perception.pipeline.LedTracker` from the pixels on.
* :class:`FastSensor` (no rendering): the exact point projection of the three LED centres
  into the two views by the same model the renderer draws (pinhole virtual cameras at
  ``PSVSConfig.centres_m``, :func:`psvs_sim.optics.projection.project_pinhole`), so that
  both modes simulate one sensor; LEDs off a view dropped; Gaussian centroid noise of
  ``sigma_px`` per axis; then the same pipeline from the centroids on
  (:func:`psvs_sim.perception.pipeline.estimate_from_pixels`).

``measure(world)`` returns a :class:`psvs_sim.perception.result.PerceptionResult`. Each
sensor draws its noise from the generator it was given (the run's single generator, reseeded
in place by the loop).

Belief against truth: the world is seen with the true PSVS (``config``); perception is given
``belief`` (default: the truth), the calibration a user would have, so calibration errors
reach the pose as they would on a real rig. ``hide(mask)`` hides LEDs from views until the
next call (``mask[view, led]``, views left, right): an occluded LED.
The renderer is created on the first image (lazily), so that a sensor can be built in a
parent process and used in a spawned or forked worker.
"""

from __future__ import annotations

import mujoco
import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import invert_pose, transform_points
from psvs_sim.optics.projection import project_pinhole_unchecked
from psvs_sim.perception.pipeline import LedTracker, estimate_from_pixels
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sensor.exposure import LIT_SCENE_GAIN, led_exposure_model
from psvs_sim.sim.world import TOB_BODY

#: Centroid noise (px, 1 sigma per axis) of the fast path with the default sensor noise: the
#: frame-to-frame standard deviation of the six LED centroids detected in 60 complex images
#: of the paradigm-1 goal rendered with ``SensorEffects()`` is 0.009-0.011 px (mean 0.0094;
#: the LEDs' glows stay below full scale, so their cores carry shot noise); we take 0.01.
#: (The rendered centroids also carry a fixed rendering offset of about 0.01 px rms, and the
#: right view the fitted plate pinhole's offset from the shared one, up to 0.07 px at the
#: goal, which the fast path does not model.)
DEFAULT_CENTROID_SIGMA_PX = 0.01
#: Matching tolerance scale given to the pipeline when the centroids are exact.
_MIN_MATCH_SIGMA_PX = 0.05


def true_T_cam_tob(world) -> np.ndarray:
    """The TOB pose in the real camera frame from the simulated state."""
    return invert_pose(world.T_world_cam()) @ world.T_world_tob


class TobPoseCache:
    """``derive(T_world_tob)``, recomputed only when the TOB has moved in the simulation
    (its mocap position or orientation changed): ``cache(world)``."""

    def __init__(self, derive):
        self._derive, self._key, self._value = derive, None, None

    def __call__(self, world):
        d, i = world.data, world.mocap_id
        key = d.mocap_pos[i].tobytes() + d.mocap_quat[i].tobytes()
        if key != self._key:
            self._key, self._value = key, self._derive(world.T_world_tob)
        return self._value


class FastSensor:
    """Exact LED projection + centroid noise + perception from the centroids on."""

    mode = "fast"

    def __init__(self, config, target, rng: np.random.Generator, sigma_px: float = DEFAULT_CENTROID_SIGMA_PX,
                 belief=None):
        self._project, self._perceive = project_pinhole_unchecked, estimate_from_pixels
        self.config, self.target, self.rng, self.sigma_px = config, target, rng, float(sigma_px)
        self.belief = config if belief is None else belief
        self.hidden = None
        self._leds = target.led_positions()
        self._leds_world = TobPoseCache(lambda T_world_tob: transform_points(T_world_tob, self._leds))
        self.last_pixels = None

    def leds_cam(self, world) -> np.ndarray:
        """(3, 3) LED centres in the real camera frame from the simulated state."""
        T_wc = world.T_world_cam()
        return (self._leds_world(world) - T_wc[:3, 3]) @ T_wc[:3, :3]

    def pixels(self, world) -> np.ndarray:
        """(2, 3, 2) noisy LED centroids [view, LED], NaN where an LED is not on the sensor."""
        # simulated poses: finite points, no input checks needed
        proj = self._project(self.config, self.leds_cam(world))
        uv = proj.uv  # a new array of this projection's own
        uv[~proj.visible] = np.nan
        if self.hidden is not None:
            uv[self.hidden] = np.nan
        if self.sigma_px > 0:
            uv += self.rng.normal(0.0, self.sigma_px, uv.shape)
        return uv

    def measure(self, world):
        self.last_pixels = self.pixels(world)
        return self._perceive(self.belief, self.last_pixels, max(self.sigma_px, _MIN_MATCH_SIGMA_PX), self.target)

    def hide(self, mask) -> None:
        self.hidden = None if mask is None or not np.any(mask) else np.asarray(mask, dtype=bool)

    def reset(self) -> None:
        self.last_pixels = None
        self.hidden = None

    def close(self) -> None:
        pass


class ImageSensor:
    """Rendered complex image + the LED tracker. ``effects``: a ``SensorEffects``;
    ``lit_scene_gain``: the exposure set for the LEDs (``psvs_sim.sensor.exposure``; 1 = the
    scene as lit)."""

    mode = "image"

    def __init__(self, config, target, rng: np.random.Generator, effects=None, rgb: bool = False,
                 lit_scene_gain: float | None = None, belief=None):
        self.config, self.target, self.rng, self.effects, self.rgb = config, target, rng, effects, rgb
        self.belief = config if belief is None else belief
        self.hidden = None
        self._led_rgba = None
        self.lit_scene_gain = lit_scene_gain
        self._camera = None
        self._camera_model = None
        self._tracker = None
        self.last_image = None

    def camera(self, world):
        if self._camera is None or self._camera_model is not world.model:
            effects = SensorEffects() if self.effects is None else self.effects
            gain = LIT_SCENE_GAIN if self.lit_scene_gain is None else self.lit_scene_gain
            # The views render the world's state (data) with a dimmed copy of its model.
            model = led_exposure_model(world.model, gain)
            self._camera = ComplexCamera(model, self.config, effects=effects, rgb=self.rgb, rng=self.rng)
            self._camera_model = world.model
        return self._camera

    def render(self, world) -> np.ndarray:
        return self.camera(world).render(world.data).image

    def measure(self, world):
        if self._tracker is None:
            self._tracker = LedTracker(self.belief, self.target)
        self._show_leds(world)
        self.last_image = self.render(world)
        return self._tracker.process(self.last_image)

    def hide(self, mask) -> None:
        """Hide LEDs (``mask[view, led]``). A rendered complex image shows both views of one
        scene, so an LED is hidden from both or neither: a mask that hides it from one view only
        is an error."""
        if mask is None or not np.any(mask):
            self.hidden = None
            return
        mask = np.asarray(mask, dtype=bool)
        if np.any(mask[0] != mask[1]):
            raise InvalidInputError("the rendered sensor can hide an LED from both views only (view 'both')")
        self.hidden = mask[0]

    def _show_leds(self, world) -> None:
        """Give the LED geoms of the camera's model the transparency the mask asks for."""
        model = self.camera(world).model
        if self._led_rgba is None:
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{TOB_BODY}_led{i}") for i in range(3)]
            self._led_ids = np.array(ids)
            self._led_rgba = model.geom_rgba[self._led_ids].copy()
        alpha = self._led_rgba[:, 3] if self.hidden is None else np.where(self.hidden, 0.0, self._led_rgba[:, 3])
        model.geom_rgba[self._led_ids, 3] = alpha

    def reset(self) -> None:
        self.hidden = None
        if self._tracker is not None:
            self._tracker.reset()

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None
