"""The PSVS on a MuJoCo body: its two virtual cameras and the housing visual.

Everything comes from a :class:`psvs_sim.optics.config.PSVSConfig` (virtual camera
poses, intrinsics, and the mirrors sized by eqs. 2-4 in ``config.mirrors``), so that
changing the baseline, the plate or the construction case needs no hand edit of a model.
The left camera is the config's virtual camera; the right one is the pinhole fitted to
the exact projection through the plate (:mod:`psvs_sim.sensor.plate_pinhole`), which
halves the pinhole error of the shared-K model. A built PSVS (``PSVSConfig`` tolerances)
puts each camera at its virtual pose through the mirrors as built; a lens that distorts
widens both renders (:mod:`psvs_sim.sensor.lens_remap`), which the complex camera then
resamples into the sensor's image. The housing is drawn as designed.

The housing geoms are visuals: geom group 2, no collisions (contype = conaffinity = 0),
no mass (the housing's mass belongs to the robot model's flange body). The PSVS views
hide group 2, since the virtual cameras sit inside the housing.
"""

from __future__ import annotations

import mujoco
import numpy as np

from psvs_sim.geometry import make_pose, matrix_to_quat_wxyz
from psvs_sim.sensor.lens_remap import render_scale, scaled_intrinsics
from psvs_sim.sensor.mujoco_camera import add_camera
from psvs_sim.sensor.plate_pinhole import right_view_pinhole

VIEWS = ("left", "right")
HOUSING_GROUP = 2
_MIRROR_THICKNESS_M = 0.002


def camera_name(prefix: str, view: str) -> str:
    """MuJoCo name of a PSVS virtual camera (``view`` is ``"left"`` or ``"right"``)."""
    return f"{prefix}_{view}"


def add_psvs(body: mujoco.MjsBody, config, prefix: str = "psvs") -> dict[str, mujoco.MjsCamera]:
    """Add the PSVS to ``body`` (whose frame is the flange frame): the virtual cameras
    ``{prefix}_left`` and ``{prefix}_right`` and the housing visual. Returns the cameras."""
    cams = {}
    for view in VIEWS:
        K, T_cam_view = view_pinhole(config, view)
        K = scaled_intrinsics(K, render_scale(config)) if config.has_lens_model else K
        cam = add_camera(body, camera_name(prefix, view), config.T_flange_cam @ T_cam_view, K, config.width_px, config.height_px)
        # MuJoCo offsets the two eyes of a camera by +-ipd/2 in stereo rendering; our views
        # are separate cameras, so both eyes must coincide with the camera itself.
        cam.ipd = 0.0
        cams[view] = cam
    _add_housing(body, config, prefix)
    return cams


def view_pinhole(config, view: str) -> tuple[np.ndarray, np.ndarray]:
    """(K, T_cam_view) of the pinhole that renders ``view`` (before any lens remap): the
    config's virtual camera for the left view (exact), the least-squares fit to the exact
    projection for the right (``plate_pinhole.right_view_pinhole``). The plate's fit does
    not depend on the mirrors, so for a built PSVS it is made with the built plate behind
    the drawing's mirrors (whose unfolding is the translation ``right_translation_m``),
    then carried through the built mirrors' unfolding."""
    if view == "left":
        return config.K, config.virtual_camera_poses()["left"]
    if not config.has_tolerances:
        K, centre = right_view_pinhole(config.nominal())
        return K, make_pose(t=centre)
    plate = config.nominal().replace(splitter_tilt_rad=config.splitter_tilt_rad,
                                     splitter_thickness_error_m=config.splitter_thickness_error_m)
    K, centre = right_view_pinhole(plate)
    return K, np.linalg.inv(config.unfolding["right"]) @ make_pose(t=centre - config.right_translation_m)


def _visual_geom(body, name, T_body_geom, half_sizes, rgba):
    g = body.add_geom()
    g.name = name
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = list(half_sizes)
    g.pos = T_body_geom[:3, 3]
    g.quat = matrix_to_quat_wxyz(T_body_geom[:3, :3])
    g.rgba = list(rgba)
    g.group = HOUSING_GROUP
    g.contype = 0
    g.conaffinity = 0
    g.density = 0.0
    return g


def _add_housing(body, config, prefix: str) -> None:
    T_fc = config.T_flange_cam
    silver, glass, dark = (0.78, 0.82, 0.86, 1.0), (0.55, 0.75, 0.85, 0.45), (0.12, 0.12, 0.13, 1.0)
    corners = []
    for mr in config.mirrors:
        y = np.cross(mr.normal, mr.axis_u)
        R = np.column_stack([mr.axis_u, y, mr.normal])
        mid = mr.centre + 0.5 * (mr.u_min + mr.u_max) * mr.axis_u
        # A mirror's box is centred on its reflecting face; the splitter plate lies behind its
        # front face along +normal (the side the transmitted rays exit, as optics traces it).
        thick = mr.thickness if mr.thickness > 0 else _MIRROR_THICKNESS_M
        if mr.thickness > 0:
            mid = mid + 0.5 * mr.thickness * mr.normal
        half = (0.5 * (mr.u_max - mr.u_min), mr.half_height, 0.5 * thick)
        _visual_geom(body, f"{prefix}_{mr.name}", T_fc @ make_pose(R, mid), half, glass if mr.thickness > 0 else silver)
        corners += [mr.centre + u * mr.axis_u + s * mr.half_height * np.array([0.0, 1.0, 0.0]) for u in (mr.u_min, mr.u_max) for s in (-1, 1)]
    # Base plate under the mirrors (+Y is down in the camera frame) and the camera body behind O.
    lo, hi = np.min(corners, axis=0), np.max(corners, axis=0)
    half_base = (0.5 * (hi[0] - lo[0]) + 0.005, 0.003, 0.5 * (hi[2] - lo[2]) + 0.005)
    _visual_geom(body, f"{prefix}_base", T_fc @ make_pose(t=[0.5 * (lo[0] + hi[0]), hi[1] + 0.003, 0.5 * (lo[2] + hi[2])]), half_base, dark)
    _visual_geom(body, f"{prefix}_camera_body", T_fc @ make_pose(t=[0.0, 0.0, -0.035]), (0.022, 0.022, 0.03), dark)
