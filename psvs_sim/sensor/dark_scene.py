"""What a render at a dim exposure may leave out: geoms and a sky that provably draw 0 DN.

At the LED exposure (:mod:`psvs_sim.sensor.exposure`) the lit scene rounds to 0 DN and
only emissive geoms (the LEDs' glows) show; the rest matters only where it hides them.
A geom is **dark** when a bound on its colour from MuJoCo's classic renderer rounds to
0 in an 8-bit view; every other geom is **bright**. A dark geom is left out of a frame
when it cannot hide any bright geom from either eye: every pixel it covers would show
only dark geoms or the black clear colour behind it, i.e. 0 DN, either way. The infinite
floor and the table cost two thirds of the servo's views on a CPU rasteriser (measured:
``psvs-sim bench --only sensor``, ``complex_render_views_full_ms`` against
``complex_render_views_ms``), and a sky in view costs as much as the floor.

The colour bound follows ``mjr_render`` (OpenGL fixed-function lighting, clear colour
black): a fragment's colour is at most ``min(1, e*c + c*A + s*S) * t`` per channel, with
``c`` the largest RGB component of the geom's colour, ``e`` its emission, ``s`` its
specular, ``t`` its texture's largest colour texel (1 without texture), ``A`` the sum of
every light's ambient and diffuse colour (plus the 0.3 global ambient MuJoCo adds when
there is no light) and ``S`` that of their specular colours, each light weighted by its
largest attenuation factor (1 for a directional light, ``1 / attenuation[0]`` for a spot
light; MuJoCo's renderer does not set up other light types, so they void the bound). A
dark transparent geom is kept: blended over a bright one it dims it even from behind.

"Cannot hide": a dark plane (seen from its front by both eyes, hence drawn opaque) when
every bright geom's bounding sphere lies wholly in front of it (a ray from an eye to a
point in front of the plane never crosses it); any other dark geom when it is apart from
every **sightline**, the convex hull of an eye and a bright geom's bounding sphere (which
holds every ray from that eye to that geom): its bounding sphere misses the hull, or an
axis separates the two, either the direction from the nearest point of the eye-to-centre
segment to the geom's centre or one of the geom's own axes (a table top under a hovering
target: its face normal), using the geom's exact support (``scene_geoms.half_extent_along``;
MuJoCo draws curved primitives as polygons inside them). Every separation must exceed
0.1 mm, far above float32 rounding (:func:`solids_may_hide`). Bright geoms without a bounding sphere (planes,
decorations) keep the whole scene. Nothing is left out while the renderer could make a
dark geom matter in other ways: a drawn sky behind it, shadows, reflections, fog,
segmentation or depth rendering, a scene transform or an orthographic eye.

The sky (``mjr_render`` draws the first skybox texture unlit, then the horizon haze in
``vis.rgba.haze``) is dark when that texture is all zeros and the haze rounds to 0; it is
then skipped while every bright geom lies inside it (it would hide them otherwise: it
writes depth before the transparent geoms are drawn). Tested pixel-identical in
``tests/sensor/test_dark_scene.py``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from psvs_sim.jit import njit
from psvs_sim.sensor.scene_geoms import SUPPORT_NONE, geom_supports, half_extent_along, remove_geoms

_G = mujoco.mjtGeom
_R = mujoco.mjtRndFlag
#: A colour bound times 255 below this rounds to 0 DN in the 8-bit framebuffer.
_ROUNDS_TO_ZERO = 0.5
#: MuJoCo's global ambient light when a scene has no light (``initLights`` in render_gl3.c).
_NO_LIGHT_AMBIENT = 0.3
#: Scene flags under which a left-out dark geom could still change a pixel.
_UNSAFE_FLAGS = (_R.mjRND_FOG, _R.mjRND_DEPTH, _R.mjRND_SEGMENT, _R.mjRND_IDCOLOR)
#: Clearance every separation test demands: far above the float32 rounding of scene positions.
_MARGIN_M = 1e-4
_OPAQUE_ALPHA = 0.995  # mjr_render draws geoms with a lower alpha as transparent


def texel_peaks(model: mujoco.MjModel) -> np.ndarray:
    """Largest colour texel of each texture of ``model``, in [0, 1] (alpha excluded)."""
    peaks = np.zeros(model.ntex)
    for t in range(model.ntex):
        n = int(model.tex_nchannel[t])
        size = int(model.tex_width[t]) * int(model.tex_height[t]) * n
        texels = model.tex_data[model.tex_adr[t]:model.tex_adr[t] + size].reshape(-1, n)
        peaks[t] = texels[:, :3].max(initial=0) / 255.0
    return peaks


def sky_is_dark(model: mujoco.MjModel, peaks: np.ndarray) -> bool:
    """The skybox MuJoCo draws (the first one) and its horizon haze render 0 DN."""
    sky = np.flatnonzero(model.tex_type == mujoco.mjtTexture.mjTEXTURE_SKYBOX)
    haze = float(np.max(model.vis.rgba.haze[:3]))
    return sky.size == 0 or (peaks[sky[0]] == 0.0 and haze * 255.0 < _ROUNDS_TO_ZERO)


def light_sums(scn: mujoco.MjvScene) -> tuple[float, float] | None:
    """``(A, S)`` of the module docstring for the scene's lights, or None if unbounded."""
    ambient_diffuse, specular = (0.0, 0.0) if scn.nlight else (_NO_LIGHT_AMBIENT, 0.0)
    for light in scn.lights[:scn.nlight]:
        if light.type == mujoco.mjtLightType.mjLIGHT_DIRECTIONAL:
            factor = 1.0
        elif light.type == mujoco.mjtLightType.mjLIGHT_SPOT and light.attenuation[0] > 0 and min(light.attenuation[1:]) >= 0:
            factor = 1.0 / float(light.attenuation[0])
        else:
            return None
        ambient_diffuse += factor * float(np.max(light.ambient + light.diffuse))
        specular += factor * float(np.max(light.specular))
    return ambient_diffuse, specular


class DarkSceneCuller:
    """Leaves out of a built ``mjvScene`` the dark geoms that cannot hide a bright one, and
    tells whether a dark sky may be skipped. Built once per model (its textures as the
    renderer uploaded them)."""

    def __init__(self, model: mujoco.MjModel):
        self._peaks = texel_peaks(model)
        self._mat_texid = np.asarray(model.mat_texid)[:, mujoco.mjtTextureRole.mjTEXROLE_RGB] if model.nmat else None
        self.sky_dark = sky_is_dark(model, self._peaks)
        self._sky_inner = 0.7 * math.cos(math.pi / max(3, int(model.vis.quality.numslices)))
        self._shadows = model.vis.quality.shadowsize > 0

    def _texture_peak(self, g) -> float:
        # mjr_render textures a geom only if it has a material (renderGeom)
        if g.matid < 0:
            return 1.0
        tex = g.texid if g.texid >= 0 else self._mat_texid[g.matid]
        return float(self._peaks[tex]) if tex >= 0 else 1.0

    def classify(self, scn: mujoco.MjvScene, geoms) -> tuple[list[int], np.ndarray, np.ndarray] | None:
        """``(droppable, bright_centres, bright_radii)``: the opaque dark geoms (candidates to
        leave out) and the bright geoms' bounding spheres; None when nothing may be left out:
        the scene's lighting or settings allow no bound, a bright geom has no bounding sphere,
        or no geom is dark and the sky is not (a lit render)."""
        flags = scn.flags
        if any(flags[f] for f in _UNSAFE_FLAGS) or scn.enabletransform or any(c.orthographic for c in scn.camera):
            return None
        if self._shadows and flags[_R.mjRND_SHADOW] and any(l.castshadow for l in scn.lights[:scn.nlight]):
            return None
        sums = light_sums(scn)
        if sums is None:
            return None
        ambient_diffuse, specular = sums
        reflections = flags[_R.mjRND_REFLECTION]
        dark, bright = [], []
        for i in range(scn.ngeom):
            g = geoms[i]
            if reflections and g.reflectance > 0:
                return None  # a mirror shows geoms from elsewhere: the occlusion test does not hold
            rgba = g.rgba
            c = float(max(rgba[0], rgba[1], rgba[2]))
            bound = min(1.0, g.emission * c + c * ambient_diffuse + g.specular * specular) * self._texture_peak(g)
            if bound * 255.0 < _ROUNDS_TO_ZERO and not g.label:
                if rgba[3] >= _OPAQUE_ALPHA:
                    dark.append(i)
            else:
                bright.append(g)
        if not dark and not self.sky_dark:
            return None  # nothing to leave out (a lit render)
        for g in bright:
            if g.objtype != mujoco.mjtObj.mjOBJ_GEOM or g.type == _G.mjGEOM_PLANE or not g.modelrbound > 0:
                return None  # a bright geom without a bounding sphere
        centres = np.array([g.pos for g in bright], float).reshape(-1, 3)
        return dark, centres, np.array([g.modelrbound for g in bright], float)

    def bright_inside_sky(self, scn: mujoco.MjvScene, centres: np.ndarray, radii: np.ndarray) -> bool:
        """Every bright geom lies inside the skybox ``mjr_render`` would draw (its polygonal
        cylinder of radius and half-height 0.7 x far, centred at the mean eye)."""
        eyes = [np.asarray(c.pos, float) for c in scn.camera]
        head = 0.5 * (eyes[0] + eyes[1])
        reach = 0.99 * self._sky_inner * 0.5 * (scn.camera[0].frustum_far + scn.camera[1].frustum_far)
        return bool(np.all(np.linalg.norm(centres - head, axis=1) + radii < reach))

    def drop(self, scn: mujoco.MjvScene, geoms, dark: list[int], centres: np.ndarray, radii: np.ndarray) -> int:
        """Leave out the ``dark`` geoms that cannot hide a bright geom from either eye (the
        others keep their order); returns how many were left out."""
        eyes = np.array([c.pos for c in scn.camera], float)
        solids = [i for i in dark if geoms[i].type != _G.mjGEOM_PLANE]
        gone = [i for i in dark if geoms[i].type == _G.mjGEOM_PLANE and not _plane_may_hide(geoms[i], eyes, centres, radii)]
        if solids:
            pos = np.array([geoms[i].pos for i in solids], float)
            may_hide = solids_may_hide(pos, *geom_supports([geoms[i] for i in solids]), eyes,
                                       np.asarray(centres, float), np.asarray(radii, float))
            gone += [i for i, hides in zip(solids, may_hide) if not hides]
        if gone:
            remove_geoms(scn, geoms, set(gone))
        return len(gone)


def _plane_may_hide(g, eyes: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> bool:
    """A dark plane hides nothing bright when both eyes (so it is drawn opaque) and every
    bright sphere lie in front of it: a ray between two points in front never crosses it."""
    pos, normal = np.asarray(g.pos, float), np.asarray(g.mat, float).reshape(3, 3)[:, 2]
    return bool(np.any((eyes - pos) @ normal <= _MARGIN_M) or np.any((centres - pos) @ normal <= radii + _MARGIN_M))


@njit
def solids_may_hide(pos, kinds, sizes, bounds, axes, eyes, centres, radii):
    """(n,) booleans: whether each dark solid meets a sightline of an eye (``eyes`` (2, 3))
    and a bright geom's bounding sphere (``centres`` (m, 3), ``radii`` (m,)), by the tests of
    the module docstring ("cannot hide"). The solids: centres ``pos`` (n, 3) and supports
    ``kinds``, ``sizes``, ``bounds``, ``axes`` (n, 3, 3) (``scene_geoms.geom_supports``).
    Its NumPy statement is ``tests/sensor/test_dark_scene.py``'s ``_solids_may_hide``."""
    n, pairs = pos.shape[0], eyes.shape[0] * centres.shape[0]
    out = np.zeros(n, np.bool_)
    gap, dist, open_ = np.empty((pairs, 3)), np.empty(pairs), np.empty(pairs, np.bool_)
    for k in range(n):
        # the segment from each eye to each bright centre, and its point nearest the solid's centre
        meets_sphere, degenerate = False, False
        for p in range(pairs):
            start, end = eyes[p // centres.shape[0]], centres[p % centres.shape[0]]
            seg0, seg1, seg2 = end[0] - start[0], end[1] - start[1], end[2] - start[2]
            rel0, rel1, rel2 = pos[k, 0] - start[0], pos[k, 1] - start[1], pos[k, 2] - start[2]
            s = (rel0 * seg0 + rel1 * seg1 + rel2 * seg2) / max(seg0 * seg0 + seg1 * seg1 + seg2 * seg2, 1e-300)
            s = min(max(s, 0.0), 1.0)
            gap[p, 0], gap[p, 1], gap[p, 2] = rel0 - s * seg0, rel1 - s * seg1, rel2 - s * seg2
            dist[p] = np.sqrt(gap[p, 0] ** 2 + gap[p, 1] ** 2 + gap[p, 2] ** 2)
            r = radii[p % centres.shape[0]]
            if dist[p] - bounds[k] <= r + _MARGIN_M:
                meets_sphere = True
            if not dist[p] > 0.0:
                degenerate = True
        if not meets_sphere:
            continue
        if kinds[k] == SUPPORT_NONE or degenerate:
            out[k] = True
            continue
        for p in range(pairs):
            extent = half_extent_along(kinds[k], sizes[k], bounds[k], axes[k], gap[p] / dist[p])
            open_[p] = dist[p] - extent <= radii[p % centres.shape[0]] + _MARGIN_M
        for j in range(3):
            if not open_.any():
                break
            axis = axes[k, :, j]
            c = pos[k, 0] * axis[0] + pos[k, 1] * axis[1] + pos[k, 2] * axis[2]
            e = half_extent_along(kinds[k], sizes[k], bounds[k], axes[k], axis)
            for p in range(pairs):
                start, end = eyes[p // centres.shape[0]], centres[p % centres.shape[0]]
                r = radii[p % centres.shape[0]]
                a = start[0] * axis[0] + start[1] * axis[1] + start[2] * axis[2]
                b = end[0] * axis[0] + end[1] * axis[1] + end[2] * axis[2]
                open_[p] = open_[p] and c + e + _MARGIN_M >= min(a, b - r) and c - e - _MARGIN_M <= max(a, b + r)
        out[k] = open_.any()
    return out
