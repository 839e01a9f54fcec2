"""Rendered complex images of the PSVS (paper eq. 1): ``IC = k*IL + (1-k)*IR``.

How it renders (measured: ``psvs-sim bench --only sensor``): MuJoCo's side-by-side
stereo mode draws two eyes into the two halves of one viewport in a single
``mjr_render``; the left eye is the left virtual camera and the right eye the right
virtual camera (its own pose and frustum, from ``mjv_updateCamera``), so one
``mjv_updateScene``, one render pass and one read of a 2W x H buffer (``gl_readback``) give
both views (tested pixel-identical to two plain renders; with a skybox, MuJoCo centres
the sky at the mean of the two eyes, which moves sky pixels by up to 1 DN). Infinite
planes (a world's floor) are drawn after the geoms in front of them, so that the depth
test skips their covered fragments, and the skybox is skipped when the floor hides it:
same picture, less texturing (``_draw_planes_late``, ``_sky_hidden``). At a dim exposure
(the servo's LED exposure) the geoms and the sky that provably draw 0 DN and hide no
bright geom are left out of the frame altogether (``psvs_sim.sensor.dark_scene``: the
floor, the table and the sky in paradigm 1; views 3x faster, pixel-identical); every
pixel outside the bright geoms is then 0 DN, so only the boxes round their projected
bounding spheres are read back, converted and lifted where clipped (``_lit_box``). Each view
is a pinhole: the right one is fitted to the exact projection through the plate
(``plate_pinhole``). Grayscale (the paper's monochrome camera) is the luminance of the
rendered RGB (ITU-R BT.601 weights, OpenCV's ``COLOR_RGB2GRAY``); the blend is OpenCV's
``addWeighted`` (saturating), tested equal to :func:`psvs_sim.optics.complex_image.blend`
(up to exact ties for k other than 0.5). With sensor effects, the blend is taken in
float32 and :meth:`psvs_sim.sensor.effects.SensorEffects.quantise` applies them and
quantises, with the image's noise field drawn on a thread of the camera's own while the
views render.

Light sources: a rendered view pixel at full scale (255) is clipped radiance; psvs_sim
models such pixels (the LEDs' emissive cores) as a light source far brighter than the
sensor's full well, which saturates the complex image even after the splitter's loss
(``IC = 255`` there; 4x full scale, ``CLIPPED_VIEW_DN``, before the sensor effects). Scene lights must keep diffuse surfaces below full
scale in a view (the bench scene does).

The GL context is created lazily at the first render, so a ComplexCamera can be built
before Gymnasium vector workers fork, and it pickles (without GL state) to spawned
workers. A process that has already rendered must use the ``spawn`` start method: Mesa's
rasteriser threads do not survive a fork.
"""

from __future__ import annotations

import copy
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from psvs_sim.errors import ModelError
from psvs_sim.geometry import R_MJCAM_CVCAM, invert_pose, make_pose, quat_wxyz_to_matrix
from psvs_sim.sensor.dark_scene import DarkSceneCuller
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sensor import lens_remap
from psvs_sim.sensor.ground_truth import led_pixels
from psvs_sim.sensor.psvs_rig import HOUSING_GROUP, VIEWS, camera_name, view_pinhole
from psvs_sim.sensor.scene_geoms import copy_geom, half_extent
from psvs_sim.targets import LedTarget

#: DN given to a clipped view pixel in the float (sensor effects) path: 4x full scale.
CLIPPED_VIEW_DN = 4.0 * 255.0
#: Geom groups the PSVS views never see: housing/robot visuals and collision geoms.
HIDDEN_GROUPS = (HOUSING_GROUP, 3)
_GLCAMERA_FIELDS = ("pos", "forward", "up", "frustum_center", "frustum_width", "frustum_bottom", "frustum_top",
                    "frustum_near", "frustum_far", "orthographic")


def _draw_planes_late(geoms, ngeom: int) -> None:
    """Move each non-reflective plane behind the geoms that follow it and stand clear of it.

    ``mjr_render`` draws opaque geoms in list order, and a model lists the world body's
    floor first: every floor fragment is then textured, even where the table drawn next
    covers it. Drawn later, the depth test rejects the covered fragments before texturing
    (llvmpipe: about 2 ms a frame in paradigm 1's robot world). The picture stays the same:
    where depths differ the nearest surface wins in any order, and exactly equal depths
    (MuJoCo's depth test lets the later geom win those) only occur where surfaces touch,
    so a plane never moves past a geom that comes within ``_CLEARANCE_M`` of it (the legs
    of a table standing on the floor), nor past another plane; the other geoms keep their
    order. Reflective planes stay put: MuJoCo lets only the first reflective geom in the
    list reflect.
    """
    order = list(range(ngeom))
    planes = [i for i in order if geoms[i].type == mujoco.mjtGeom.mjGEOM_PLANE and geoms[i].reflectance == 0]
    for plane in planes:
        normal = geoms[plane].mat.reshape(3, 3)[:, 2]
        origin = geoms[plane].pos
        at = order.index(plane)
        stop = at + 1
        while stop < ngeom and _clear_of_plane(geoms[order[stop]], normal, origin):
            stop += 1
        order.insert(stop - 1, order.pop(at))
    first = next((slot for slot, i in enumerate(order) if slot != i), ngeom)
    moved = [copy.copy(geoms[i]) for i in order[first:]]
    for slot, src in enumerate(moved, start=first):
        copy_geom(src, geoms[slot])


_CUBE = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])


def _lit_box(eye, aspect: float, width: int, height: int, centres: np.ndarray, radii: np.ndarray):
    """``(x0, y0, x1, y1)``: the pixels of one eye's ``width`` x ``height`` viewport (OpenGL's
    window coordinates, rows from the bottom) outside which none of the spheres ``centres``
    (m, 3), ``radii`` (m,) draws, or None when that is not known (a sphere reaches behind
    the eye). A sphere lies in its cube, and a perspective projection maps a convex body in
    front of the eye onto the convex hull of its corners' images: the box of the projected
    corners, grown by a pixel, holds every pixel centre the sphere's fragments cover."""
    forward, up, right, half = _eye_axes(eye, aspect)
    rel = (centres[:, None, :] + radii[:, None, None] * _CUBE).reshape(-1, 3) - np.asarray(eye.pos, float)
    depth = rel @ forward
    if eye.orthographic or not np.all(depth > 1e-9):
        return None
    near = eye.frustum_near
    u = ((rel @ right) * (near / depth) - (eye.frustum_center - half)) * (width / (2.0 * half))
    v = ((rel @ up) * (near / depth) - eye.frustum_bottom) * (height / (eye.frustum_top - eye.frustum_bottom))
    x0, y0 = min(max(math.floor(u.min()) - 1, 0), width), min(max(math.floor(v.min()) - 1, 0), height)
    x1, y1 = max(min(math.ceil(u.max()) + 1, width), x0), max(min(math.ceil(v.max()) + 1, height), y0)
    return (x0, y0, x1, y1)


#: A geom that stays this far from a plane cannot tie with it in depth (the 32-bit float
#: depth buffer resolves about 1e-6 of the distance).
_CLEARANCE_M = 1e-3


def _clear_of_plane(geom, normal, origin) -> bool:
    """The geom lies wholly on one side of the plane, ``_CLEARANCE_M`` or more away."""
    extent = half_extent(geom, normal)
    if extent is None:  # planes, decorations without a model bound: assume they touch
        return False
    return abs(float(normal @ (geom.pos - origin))) > extent + _CLEARANCE_M


def _sky_hidden(geoms, ngeom: int, eyes, aspect: float, haze: float) -> bool:
    """True if an opaque infinite plane (the floor) fills both eyes' views nearer than any
    point of MuJoCo's skybox and horizon haze, which then draw nothing visible.

    ``mjr_render`` draws the skybox after the opaque geoms, centred at the mean eye
    (``head``): a cylinder of radius and half-height ``0.7 * frustum_far``, and the haze a
    band at ``(1 - vis.map.haze)`` times that radius or more. Skipping both saves about
    1.5 ms a frame on llvmpipe (their covered fragments still cost). Along a pixel ray the
    floor's hit distance is quasi-convex over the image rectangle, so the four frustum
    corners bound every pixel (and the floor's grid reaches beyond the skybox).
    ``aspect``: width / height of one eye's viewport.
    """
    head = 0.5 * (np.asarray(eyes[0].pos) + np.asarray(eyes[1].pos))
    reach = 0.99 * (1.0 - haze) * 0.7 * 0.5 * (eyes[0].frustum_far + eyes[1].frustum_far)
    for i in range(ngeom):
        g = geoms[i]
        if g.type != mujoco.mjtGeom.mjGEOM_PLANE or g.size[0] or g.size[1] or g.rgba[3] < 0.995:
            continue
        normal, origin = g.mat.reshape(3, 3)[:, 2].astype(float), np.asarray(g.pos, float)
        if all(_plane_fills_view(eye, normal, origin, aspect, reach - np.linalg.norm(eye.pos - head)) for eye in eyes):
            return True
    return False


def _eye_axes(eye, aspect: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``(forward, up, right, half)`` of a perspective eye: its unit axes and the half width
    of its frustum at the near plane (``aspect``: width / height of its viewport)."""
    forward, up = np.asarray(eye.forward, float), np.asarray(eye.up, float)
    (f0, f1, f2), (u0, u1, u2) = forward.tolist(), up.tolist()
    right = np.array([f1 * u2 - f2 * u1, f2 * u0 - f0 * u2, f0 * u1 - f1 * u0])  # np.cross's terms, at a tenth of its cost
    return forward, up, right, eye.frustum_width or 0.5 * aspect * (eye.frustum_top - eye.frustum_bottom)


def _plane_fills_view(eye, normal, origin, aspect: float, reach: float) -> bool:
    """The plane is in front of the eye (not seen from behind) and every pixel ray hits it
    beyond the near plane and within ``reach`` of the eye."""
    pos = np.asarray(eye.pos, float)
    height = normal @ (pos - origin)
    if height <= 0 or eye.orthographic:  # the corner rays below are a perspective camera's
        return False
    forward, up, right, half = _eye_axes(eye, aspect)
    near = eye.frustum_near
    for x in (eye.frustum_center - half, eye.frustum_center + half):
        for y in (eye.frustum_bottom, eye.frustum_top):
            ray = forward + (x / near) * right + (y / near) * up  # unit depth along the axis
            approach = -(normal @ ray)
            if approach <= 0 or height / approach <= near or height / approach * np.linalg.norm(ray) >= reach:
                return False
    return True


@dataclass(frozen=True)
class ComplexFrame:
    """One frame: the complex image (uint8, (H, W) or (H, W, 3)), the views on request
    (the rendered views before the blend and before sensor effects), and the
    ground-truth LED projection (``psvs_sim.optics.projection.Projection``) on request."""

    image: np.ndarray
    left: np.ndarray | None = None
    right: np.ndarray | None = None
    leds: object | None = None


class ComplexCamera:
    """Renders the PSVS of ``config`` mounted in ``model`` (cameras ``{prefix}_left/right``
    added by :func:`psvs_sim.sensor.psvs_rig.add_psvs`).

    ``rng`` seeds the sensor effects (an int seed or a ``numpy.random.Generator``; the
    generator is shared, not copied, so an env can pass its own).
    """

    def __init__(self, model: mujoco.MjModel, config, prefix: str = "psvs", effects: SensorEffects = SensorEffects(),
                 rgb: bool = False, rng=None):
        self.model = model
        self.config = config
        self.effects = effects
        self.rgb = bool(rgb)
        self.k = float(config.k)
        self.width, self.height = int(config.width_px), int(config.height_px)
        self._rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._cam_ids = {}
        for view in VIEWS:
            name = camera_name(prefix, view)
            cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            if cid < 0:
                raise ModelError(f"the model has no camera named {name!r}: add the PSVS with psvs_rig.add_psvs(body, config, prefix={prefix!r})")
            self._cam_ids[view] = cid
        self._T_left_cam = invert_pose(config.virtual_camera_poses()["left"])
        # A lens that distorts: each view's render is resampled into the sensor's image.
        self._lens_maps = [lens_remap.remap_maps(config, view_pinhole(config, v)[0]) for v in VIEWS] if config.has_lens_model else None
        self._has_sky = bool(np.any(model.tex_type == mujoco.mjtTexture.mjTEXTURE_SKYBOX))
        self._culler = DarkSceneCuller(model)
        self._gl = self._ctx = self._pid = None
        self._noise = self._noise_pid = None

    # -- lazy GL state -------------------------------------------------------------------
    def _ensure_context(self) -> None:
        if self._gl is not None and self._pid == os.getpid():
            return
        # In a forked child the parent's GL objects are not ours to free: just drop them.
        # (Rendering then needs a fresh GL, which Mesa gives only if the parent never rendered.)
        self._gl = self._ctx = None
        from mujoco.gl_context import GLContext  # loads the GL backend (EGL, OSMesa): only rendering pays for it

        from psvs_sim.sensor.gl_readback import read_rgba  # PyOpenGL, on the backend just loaded

        W2, H = 2 * self.width, self.height
        gl = GLContext(W2, H)
        gl.make_current()
        vis = self.model.vis.global_
        old = (vis.offwidth, vis.offheight)
        # The offscreen buffer must hold both views side by side; the model's own setting
        # is restored right after the context has read it.
        vis.offwidth, vis.offheight = max(old[0], W2), max(old[1], H)
        try:
            ctx = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_50)
        finally:
            vis.offwidth, vis.offheight = old
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
        self._scene = mujoco.MjvScene(self.model, maxgeom=max(1000, 2 * self.model.ngeom + 100))
        self._scene.stereo = mujoco.mjtStereo.mjSTEREO_SIDEBYSIDE
        self._geoms = self._scene.geoms  # the bindings build this tuple of views on every access
        self._option = mujoco.MjvOption()
        for g in HIDDEN_GROUPS:
            self._option.geomgroup[g] = 0
        self._mjcam = mujoco.MjvCamera()
        self._mjcam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._mjcam.fixedcamid = self._cam_ids["left"]
        self._rect = mujoco.MjrRect(0, 0, W2, H)
        self._rgba_gl = np.empty((H, W2, 4), np.uint8)  # bottom-up, as OpenGL reads it
        self._read_rgba = read_rgba
        self._buf = np.empty((H, W2, 3) if self.rgb else (H, W2), np.uint8)
        self._gl, self._ctx, self._pid = gl, ctx, os.getpid()

    def _noise_thread(self) -> ThreadPoolExecutor:
        """The thread that draws each image's noise field while the views render (the field
        depends only on its seed; OpenCV releases the GIL while it draws). A forked child
        makes its own: the parent's thread does not survive the fork."""
        if self._noise is None or self._noise_pid != os.getpid():
            self._noise = ThreadPoolExecutor(1, thread_name_prefix="psvs-sensor-noise")
            self._noise_pid = os.getpid()
            self._field = np.empty((self.height, self.width * (3 if self.rgb else 1)), np.float32)
        return self._noise

    def close(self) -> None:
        """Free the GL resources and the noise thread (a later render creates them again)."""
        if self._gl is not None and self._pid == os.getpid():
            with self._gl.as_current():
                self._ctx.free()
            self._gl.free()
        self._gl = self._ctx = None
        if self._noise is not None and self._noise_pid == os.getpid():
            self._noise.shutdown()
        self._noise = None

    def __getstate__(self):
        # Picklable (spawned workers): GL objects stay behind and are made again on demand.
        state = self.__dict__.copy()
        for key in ("_gl", "_ctx", "_scene", "_geoms", "_option", "_mjcam", "_rect", "_rgba_gl", "_read_rgba", "_buf",
                    "_noise", "_field"):
            state.pop(key, None)
        state["_gl"] = state["_ctx"] = state["_pid"] = state["_noise"] = state["_noise_pid"] = None
        return state

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown: GL may already be gone
            pass

    # -- rendering -----------------------------------------------------------------------
    def render_views(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Both views, top-down, as column halves of one reused buffer (no copies)."""
        self._ensure_context()
        self._gl.make_current()
        scn = self._scene
        cam = self._mjcam
        cam.fixedcamid = self._cam_ids["left"]
        mujoco.mjv_updateScene(self.model, data, self._option, None, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
        left_eye = copy.copy(scn.camera[0])
        # The right view has its own pose and intrinsics (its fitted pinhole): update only
        # the cameras for it, then give the left eye back its own.
        cam.fixedcamid = self._cam_ids["right"]
        mujoco.mjv_updateCamera(self.model, data, cam, scn)
        eye = scn.camera[0]
        for field in _GLCAMERA_FIELDS:
            setattr(eye, field, getattr(left_eye, field))
        geoms = self._geoms
        dark = self._culler.classify(scn, geoms)  # None: nothing may be left out
        sky = self._has_sky and not (dark is not None and self._culler.sky_dark
                                     and self._culler.bright_inside_sky(scn, *dark[1:]))
        sky = sky and not _sky_hidden(geoms, scn.ngeom, scn.camera, self.width / self.height, self.model.vis.map.haze)
        boxes = None
        if dark is not None and not sky:  # a drawn sky would show where a dark geom is left out
            self._culler.drop(scn, geoms, *dark)
            # Every other pixel draws only dark geoms or the black clear colour: 0 DN.
            boxes = [_lit_box(e, self.width / self.height, self.width, self.height, *dark[1:]) for e in scn.camera]
        _draw_planes_late(geoms, scn.ngeom)
        scn.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = sky
        mujoco.mjr_render(self._rect, scn, self._ctx)
        code = cv2.COLOR_RGBA2RGB if self.rgb else cv2.COLOR_RGBA2GRAY
        W, H = self.width, self.height
        if boxes is None or None in boxes:
            self._read_rgba(self._rect, self._ctx, self._rgba_gl)
            cv2.flip(cv2.cvtColor(self._rgba_gl, code), 0, dst=self._buf)
        else:  # read only where a bright geom may draw (the readback and conversion scale with the pixels)
            self._buf.fill(0)
            for side, (x0, y0, x1, y1) in enumerate(boxes):
                if x1 > x0 and y1 > y0:
                    x0, x1 = x0 + side * W, x1 + side * W
                    part = self._read_rgba(mujoco.MjrRect(x0, y0, x1 - x0, y1 - y0), self._ctx,
                                           np.empty((y1 - y0, x1 - x0, 4), np.uint8))
                    cv2.flip(cv2.cvtColor(part, code), 0, dst=self._buf[H - y1:H - y0, x0:x1])
        # where in each view a pixel may be lit (its rows and columns; None: anywhere), for the blend
        self._lit = None if boxes is None or None in boxes or self._lens_maps is not None else \
            [(slice(H - y1, H - y0), slice(x0, x1)) for x0, y0, x1, y1 in boxes]
        if self._lens_maps is not None:
            return tuple(lens_remap.apply(half, maps) for half, maps in zip((self._buf[:, :W], self._buf[:, W:]), self._lens_maps))
        return self._buf[:, :W], self._buf[:, W:]

    def render(self, data: mujoco.MjData, views: bool = False, tob: str | None = None,
               target: LedTarget = LedTarget()) -> ComplexFrame:
        """Render the complex image for the state in ``data`` (after ``mj_forward``).

        ``views``: also return copies of the two rendered views. ``tob``: name of the LED
        target's mocap body; the frame then carries the exact LED projection.
        """
        effects = self.effects
        seed = None if effects.is_noiseless else effects.noise_seed(self._rng)
        field = None if seed is None else self._noise_thread().submit(effects.noise_field, seed, self._field)
        left, right = self.render_views(data)
        if effects.is_noiseless:
            # gamma 1e-3 rounds exact halves up, as eq. 1's reference blend does.
            image = cv2.addWeighted(left, self.k, right, 1.0 - self.k, 1e-3)
            clipped = cv2.compare(cv2.max(left, right), 255, cv2.CMP_GE)
            cv2.max(image, clipped, dst=image)
        else:
            blended = cv2.addWeighted(left, self.k, right, 1.0 - self.k, 0.0, dtype=cv2.CV_32F)
            for view, w, (rows, cols) in zip((left, right), (self.k, 1.0 - self.k), self._lit or [(slice(None),) * 2] * 2):
                part = blended[rows, cols]
                np.add(part, np.float32(w * (CLIPPED_VIEW_DN - 255.0)), out=part, where=view[rows, cols] >= 255)
            image = effects.quantise(blended, None if field is None else field.result(), overwrite=True)
        leds = led_pixels(self.config, self.tob_pose_cam(data, tob), target) if tob is not None else None
        if views:
            return ComplexFrame(image, left.copy(), right.copy(), leds)
        return ComplexFrame(image, leds=leds)

    # -- poses -----------------------------------------------------------------------------
    def camera_pose_world(self, data: mujoco.MjData) -> np.ndarray:
        """Pose of the real camera frame ``cam`` in the world (from the left virtual camera)."""
        cid = self._cam_ids["left"]
        T_world_left = make_pose(data.cam_xmat[cid].reshape(3, 3) @ R_MJCAM_CVCAM, data.cam_xpos[cid])
        return T_world_left @ self._T_left_cam

    def tob_pose_cam(self, data: mujoco.MjData, body: str = "tob") -> np.ndarray:
        """``T_cam_body`` of a body (e.g. the TOB) in the real camera frame."""
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            raise ModelError(f"the model has no body named {body!r}")
        T_world_body = make_pose(quat_wxyz_to_matrix(data.xquat[bid]), data.xpos[bid])
        return invert_pose(self.camera_pose_world(data)) @ T_world_body
