"""MuJoCo builders (``mujoco.MjSpec``) of the targets of :mod:`psvs_sim.targets`.

Each target is a mocap body (a script or an operator model moves it by writing
``data.mocap_pos/mocap_quat``) whose frame is the target's frame in
:mod:`psvs_sim.targets`; the lit/printed face looks toward the frame's -z. Target geoms
are in geom group 0 (scene objects), visible to the PSVS views, with no collisions.

* LED target (TOB): a dark plate and three LEDs centred exactly at
  ``LedTarget.led_positions()``, the plate's face one LED radius behind them. Each LED is
  its glow: a disc of the LED's radius in the target's plane, facing the lit side, whose
  emitted radiance falls smoothly from the centre to zero at the rim,
  ``(1 - rho^3)^2`` (a diffused LED dome, as the lens images it), blended over the plate.
  The exposure is a PSVS user's: the LED's peak stays below full scale
  (``LED_PEAK`` of it in a view, about 110 DN of the complex image), so that every pixel
  carries its share of the LED's light and the intensity-weighted centroid of a blob is
  the LED centre's image to a few thousandths of a pixel at any sub-pixel position. A
  hard-edged or saturated spot cannot do that: its rasterised edge pixels are all in or
  all out, and its centroid jumps by ~0.1 px as the target moves (measured with the old
  saturated emissive spheres: 0.11 px rms left view, 0.09 px right view near the
  paradigm-1 goal, i.e. ~0.3 deg of TOB tilt). The emission is far above the scene's
  lighting, so the glow hardly depends on the lights. Plate: ``plate_height_m`` along
  x (the apex direction), ``plate_width_m`` along y.
* Circle pattern (Fig. 12): a **black board with white circles**. In a complex image the
  boards of both views superimpose; white circles on black keep every circle at full
  contrast over the other view's board, whereas black circles on white are washed out
  to half contrast wherever the other view's white board lies behind them. Circles are
  cylinders 0.2 mm thick whose front face is the pattern's z = 0 plane.
* Iron plate (Fig. 11): a grey box, frame at the centre of its front face.
"""

from __future__ import annotations

import mujoco
import numpy as np

from psvs_sim.targets import CirclePattern, IronPlate, LedTarget

TARGET_GROUP = 0
_CIRCLE_THICKNESS_M = 0.0002
#: Peak radiance of an LED's glow in a view, as a fraction of full scale (per colour channel).
LED_PEAK = 0.94
#: The LEDs' colour (a light red: the monochrome image, the luminance, keeps most of the light:
#: its 8-bit steps are what limits a noise-free centroid, ~0.003 px per axis).
LED_COLOUR = (1.0, 0.9, 0.85)
# Emission = 40 x the material colour; the scene's lights (ambient plus diffuse, at most
# ~1.6 on this face in the robot scene) add at most 4 % of the peak: the glow stays below
# full scale (and at the LED exposure, psvs_sim.sensor.exposure, they add nothing).
_LED_EMISSION = 40.0
# MuJoCo blends a geom over what is behind it only if its alpha is below 1 by enough
# (measured: 0.999 is drawn opaque, 0.99 blended).
_LED_ALPHA = 0.99
_GLOW_TEXTURE_PX = 128
# The glow's square is twice the LED's diameter: the texture's coarse mipmap levels spread
# the rim a texel outward, and the square's edge must not cut that off (a hard edge).
_GLOW_SQUARE = 2.0


def led_glow_profile(rho: np.ndarray) -> np.ndarray:
    """Relative radiance of an LED's glow at ``rho`` = distance from its centre / LED radius:
    ``(1 - rho^3)^2`` inside the rim, 0 outside (zero slope at the rim, so that a sampled
    glow has no hard edge)."""
    return np.clip(1.0 - np.asarray(rho, dtype=float) ** 3, 0.0, None) ** 2


def _mocap_body(spec: mujoco.MjSpec, name: str) -> mujoco.MjsBody:
    body = spec.worldbody.add_body()
    body.name = name
    body.mocap = True
    return body


def _material(spec: mujoco.MjSpec, name: str, rgba, emission=0.0, specular=0.0, shininess=0.0):
    mat = spec.add_material()
    mat.name = name
    mat.rgba = list(rgba)
    mat.emission = emission
    mat.specular = specular
    mat.shininess = shininess
    return mat


def _geom(body, name, gtype, size, pos, material):
    g = body.add_geom()
    g.name = name
    g.type = gtype
    g.size = list(size) + [0.0] * (3 - len(size))
    g.pos = list(pos)
    g.material = material
    g.group = TARGET_GROUP
    g.contype = 0
    g.conaffinity = 0
    return g


def add_led_target(spec: mujoco.MjSpec, target: LedTarget = LedTarget(), name: str = "tob") -> mujoco.MjsBody:
    """The TOB: mocap body ``name`` (TOB frame), dark plate ``{name}_plate``, LEDs
    ``{name}_led0..2`` (glow discs centred at the LED positions)."""
    body = _mocap_body(spec, name)
    _material(spec, f"{name}_plate_mat", (0.06, 0.06, 0.07, 1.0))
    _add_led_glow(spec, name, target.led_radius_m)
    r, t = target.led_radius_m, target.plate_thickness_m
    _geom(body, f"{name}_plate", mujoco.mjtGeom.mjGEOM_BOX,
          (target.plate_height_m / 2, target.plate_width_m / 2, t / 2), (0.0, 0.0, r + t / 2), f"{name}_plate_mat")
    for i, p in enumerate(target.led_positions()):
        g = _geom(body, f"{name}_led{i}", mujoco.mjtGeom.mjGEOM_MESH, (), p, f"{name}_led_mat")
        g.meshname = f"{name}_led_disc"
    return body


def _add_led_glow(spec: mujoco.MjSpec, name: str, radius_m: float) -> None:
    """Texture ``{name}_led_glow`` (the glow profile in its alpha channel), material
    ``{name}_led_mat`` and mesh ``{name}_led_disc``: a square of ``_GLOW_SQUARE`` LED
    diameters in the target's x-y plane, facing -z, that the texture covers exactly."""
    n = _GLOW_TEXTURE_PX
    # texel centres in LED radii, the disc's centre at texture (0.5, 0.5)
    c = ((np.arange(n) + 0.5) / n * 2.0 - 1.0) * _GLOW_SQUARE
    texels = np.full((n, n, 4), 255, np.uint8)
    # MuJoCo draws a transparent geom twice (measured: alpha a gives 1 - (1 - a)^2 of it):
    # the texture's alpha is the one whose double blend is the profile.
    f = led_glow_profile(np.hypot(*np.meshgrid(c, c)))
    texels[..., 3] = np.round(255 * (1.0 - np.sqrt(1.0 - _LED_ALPHA * f)) / _LED_ALPHA)
    tex = spec.add_texture()
    tex.name = f"{name}_led_glow"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.width, tex.height, tex.nchannel = n, n, 4
    tex.data = texels.tobytes()
    rgba = [ch * LED_PEAK / _LED_EMISSION for ch in LED_COLOUR] + [_LED_ALPHA]
    mat = _material(spec, f"{name}_led_mat", rgba, emission=_LED_EMISSION)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    mesh = spec.add_mesh()
    mesh.name = f"{name}_led_disc"
    s = radius_m * _GLOW_SQUARE
    mesh.uservert = [-s, -s, 0.0, s, -s, 0.0, s, s, 0.0, -s, s, 0.0]
    mesh.usertexcoord = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0]
    mesh.userface = [0, 2, 1, 0, 3, 2]  # counter-clockwise seen from -z: the face looks along -z
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # a flat mesh has no volume


def add_circle_pattern(spec: mujoco.MjSpec, pattern: CirclePattern = CirclePattern(), name: str = "pattern") -> mujoco.MjsBody:
    """Fig. 12: mocap body ``name``, black board ``{name}_board``, white circles ``{name}_c{i}``
    (row-major, the order of ``CirclePattern.centres()``)."""
    body = _mocap_body(spec, name)
    _material(spec, f"{name}_board_mat", (0.03, 0.03, 0.03, 1.0))
    _material(spec, f"{name}_circle_mat", (0.9, 0.9, 0.9, 1.0), emission=0.25)
    bw, bh = pattern.board_size_m
    thick = 0.003
    _geom(body, f"{name}_board", mujoco.mjtGeom.mjGEOM_BOX, (bw / 2, bh / 2, thick / 2),
          (0.0, 0.0, _CIRCLE_THICKNESS_M + thick / 2), f"{name}_board_mat")
    for i, c in enumerate(pattern.centres()):
        _geom(body, f"{name}_c{i}", mujoco.mjtGeom.mjGEOM_CYLINDER, (pattern.diameter_m / 2, _CIRCLE_THICKNESS_M / 2),
              c + np.array([0.0, 0.0, _CIRCLE_THICKNESS_M / 2]), f"{name}_circle_mat")
    return body


def add_iron_plate(spec: mujoco.MjSpec, plate: IronPlate = IronPlate(), name: str = "iron_plate") -> mujoco.MjsBody:
    """Fig. 11: mocap body ``name`` with a box ``{name}_box``, long side along x, front face at z = 0."""
    body = _mocap_body(spec, name)
    _material(spec, f"{name}_mat", (0.55, 0.56, 0.58, 1.0), emission=0.2, specular=0.2, shininess=0.3)
    _geom(body, f"{name}_box", mujoco.mjtGeom.mjGEOM_BOX, (plate.width_m / 2, plate.height_m / 2, plate.thickness_m / 2),
          (0.0, 0.0, plate.thickness_m / 2), f"{name}_mat")
    return body
