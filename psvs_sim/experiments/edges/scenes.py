"""Scenes for the edge correspondence algorithm, rendered by the simulated PSVS.

Each object is a flat plate: a polygon (object frame x, y; front face at z = 0, facing
the camera) extruded by a small thickness away from the camera, as a MuJoCo mesh in the
robot-free bench scene (:mod:`psvs_sim.sensor.bench_scene`, whose world frame is the real
camera frame at the rig's nominal pose). The ground truth is the front face's outline in
the camera frame. Objects are bright diffuse grey on the scene's black background.

- ``pliers``: a pliers-like outline parallel to the image plane, narrower along X than
  the baseline, so that its two views do not overlap (paper Fig. 8);
- ``cluttered``: a board wider than the baseline (its two views overlap, so that edges of
  the two views intersect), a tilted bar and a small plate (paper Fig. 10).

This is the only module of ``psvs_sim.experiments.edges`` that imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from psvs_sim.errors import InvalidInputError
from psvs_sim.geometry import make_pose, matrix_to_quat_wxyz, rot_x, rot_y, rot_z, transform_points
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.sensor.bench_scene import BenchScene, build_bench_spec
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects

SCENES = ("pliers", "cluttered")  # each is pre-processed by the recipe of the same name (preprocess.RECIPES)
OBJECT_GROUP = 0


@dataclass(frozen=True)
class FlatObject:
    """A flat plate: ``polygon_m`` (N, 2) in its frame, placed at ``T_cam_obj``."""

    name: str
    polygon_m: np.ndarray
    T_cam_obj: np.ndarray
    grey: float = 0.8
    thickness_m: float = 0.001

    def outline_cam(self) -> np.ndarray:
        """(N, 3) vertices of the front face's outline in the camera frame (closed polygon)."""
        p = np.column_stack([self.polygon_m, np.zeros(len(self.polygon_m))])
        return transform_points(self.T_cam_obj, p)


@dataclass(frozen=True)
class EdgeScene:
    """A named scene: its objects and the PSVS that looks at it (rig at its nominal pose)."""

    name: str
    config: PSVSConfig
    objects: tuple[FlatObject, ...]

    def outlines_cam(self) -> list[np.ndarray]:
        return [o.outline_cam() for o in self.objects]


@dataclass(frozen=True)
class RenderedScene:
    """A rendered complex image (uint8 H x W) with the two views before the blend."""

    scene: EdgeScene
    image: np.ndarray
    left: np.ndarray
    right: np.ndarray


def pliers_polygon() -> np.ndarray:
    """A pliers-like outline (metres, x right, y down): jaws up, pivot, two diverging handles."""
    return np.array([
        [-0.004, -0.080], [0.004, -0.080], [0.008, -0.055], [0.011, -0.025], [0.014, -0.005],
        [0.012, 0.010], [0.022, 0.045], [0.032, 0.080], [0.030, 0.088], [0.020, 0.090],
        [0.012, 0.060], [0.003, 0.025], [-0.003, 0.025], [-0.012, 0.060], [-0.020, 0.090],
        [-0.030, 0.088], [-0.032, 0.080], [-0.022, 0.045], [-0.012, 0.010], [-0.014, -0.005],
        [-0.011, -0.025], [-0.008, -0.055],
    ])


def make_scene(name: str, config: PSVSConfig | None = None) -> EdgeScene:
    """The scene ``name`` (one of :data:`SCENES`) for ``config`` (default PSVSConfig())."""
    config = PSVSConfig() if config is None else config
    if name == "pliers":
        objects = (FlatObject("pliers", pliers_polygon(), make_pose(rot_z(np.radians(8.0)), [0.0, 0.0, 0.75]), 0.85),)
    elif name == "cluttered":
        board = np.array([[-0.085, -0.030], [0.075, -0.040], [0.090, 0.035], [-0.070, 0.045]])
        bar = np.array([[-0.006, -0.040], [0.006, -0.040], [0.006, 0.040], [-0.006, 0.040]])
        hexagon = 0.016 * np.column_stack([np.cos(np.arange(6) * np.pi / 3 + 0.2), np.sin(np.arange(6) * np.pi / 3 + 0.2)])
        objects = (
            FlatObject("board", board, make_pose(rot_x(np.radians(-15.0)), [0.0, 0.055, 0.80]), 0.85),
            FlatObject("bar", bar, make_pose(rot_y(np.radians(30.0)) @ rot_z(np.radians(20.0)), [-0.01, -0.060, 0.70]), 0.6),
            FlatObject("plate", hexagon, make_pose(None, [0.035, -0.080, 0.65]), 0.7),
        )
    else:
        raise InvalidInputError(f"scene must be one of {SCENES}, got {name!r}")
    return EdgeScene(name, config, objects)


def triangulate(polygon: np.ndarray) -> np.ndarray:
    """Ear-clipping triangulation of a simple polygon (N, 2): (N - 2, 3) vertex indices,
    each triangle counter-clockwise in the polygon's (x, y) axes."""
    pts = np.asarray(polygon, float)
    if len(pts) < 3 or not _is_simple(pts):
        raise InvalidInputError("polygon is not simple (self-intersecting or degenerate): cannot triangulate")
    idx = list(range(len(pts)))
    if _signed_area(pts) < 0:
        idx.reverse()
    tris = []
    while len(idx) > 3:
        for k in range(len(idx)):
            a, b, c = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            if _cross(pts[a], pts[b], pts[c]) <= 0:
                continue  # reflex corner: not an ear
            others = [i for i in idx if i not in (a, b, c)]
            if not any(_in_triangle(pts[i], pts[a], pts[b], pts[c]) for i in others):
                tris.append((a, b, c))
                del idx[k]
                break
        else:
            raise InvalidInputError("polygon is not simple (self-intersecting or degenerate): cannot triangulate")
    tris.append(tuple(idx))
    return np.asarray(tris, dtype=np.int64)


def _is_simple(p: np.ndarray) -> bool:
    """No two non-adjacent sides of the closed polygon touch."""
    n = len(p)
    for i in range(n):
        a, b = p[i], p[(i + 1) % n]
        for j in range(i + 2, n):
            if (j + 1) % n == i:
                continue
            c, d = p[j], p[(j + 1) % n]
            if _cross(a, b, c) * _cross(a, b, d) <= 0 and _cross(c, d, a) * _cross(c, d, b) <= 0:
                return False
    return True


def _signed_area(p: np.ndarray) -> float:
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def _cross(a, b, c) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _in_triangle(p, a, b, c) -> bool:
    return _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0


def plate_mesh(polygon: np.ndarray, thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (2N, 3) and faces of the polygon extruded from z = 0 to z = ``thickness``,
    every face wound counter-clockwise seen from outside (outward normals)."""
    pts = np.asarray(polygon, float)
    if _signed_area(pts) < 0:
        pts = pts[::-1]
    n = len(pts)
    verts = np.vstack([np.column_stack([pts, np.zeros(n)]), np.column_stack([pts, np.full(n, thickness)])])
    tris = triangulate(pts)
    front = tris[:, ::-1]  # the z = 0 face looks toward -z, the camera
    back = tris + n
    i = np.arange(n)
    j = (i + 1) % n
    sides = np.concatenate([np.stack([i, j, j + n], 1), np.stack([i, j + n, i + n], 1)])
    return verts, np.concatenate([front, back, sides])


def build_spec(scene: EdgeScene) -> mujoco.MjSpec:
    """The bench scene with the scene's objects as static mesh geoms (world = camera frame)."""
    spec = build_bench_spec(scene.config)
    for obj in scene.objects:
        verts, faces = plate_mesh(obj.polygon_m, obj.thickness_m)
        mesh = spec.add_mesh()
        mesh.name = f"{obj.name}_mesh"
        mesh.uservert = verts.ravel().tolist()
        mesh.userface = faces.ravel().tolist()
        mat = spec.add_material()
        mat.name = f"{obj.name}_mat"
        mat.rgba = [obj.grey, obj.grey, obj.grey, 1.0]
        mat.specular = 0.0
        mat.shininess = 0.0
        body = spec.worldbody.add_body()
        body.name = obj.name
        body.pos = obj.T_cam_obj[:3, 3]
        body.quat = matrix_to_quat_wxyz(obj.T_cam_obj[:3, :3])
        geom = body.add_geom()
        geom.name = f"{obj.name}_geom"
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = mesh.name
        geom.material = mat.name
        geom.group = OBJECT_GROUP
        geom.contype = 0
        geom.conaffinity = 0
    return spec


def render_scene(scene: EdgeScene, effects: SensorEffects = SensorEffects(), seed: int = 0) -> RenderedScene:
    """Render the scene's complex image with the simulated PSVS (seeded sensor effects)."""
    bench = BenchScene(scene.config, spec=build_spec(scene))
    with ComplexCamera(bench.model, scene.config, effects=effects, rng=seed) as cam:
        frame = cam.render(bench.data, views=True)
    return RenderedScene(scene, frame.image, frame.left, frame.right)
