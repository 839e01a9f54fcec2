"""MuJoCo scenes of the prism sensor: the camera at the world origin looking along world +z
(OpenCV axes: world = camera frame), mocap targets in front of it.

Lighting is off (no lights, no headlight) and every material's emission is 1, so a
surface renders exactly its albedo: the illumination (an LED band or white light) is
applied by :class:`psvs_sim.experiments.prism.sensor.PrismCamera`. Targets: the circle-grid board
(``board``, :class:`psvs_sim.experiments.prism.board.CircleGridBoard`), an edge target
(``edge``: black left half, white right half, with a black bar below for a horizontal
edge) and a point light (``point``: a small white sphere on black). Targets are parked
behind the camera until placed.
"""

from __future__ import annotations

import mujoco
import numpy as np

from psvs_sim.experiments.prism.board import CircleGridBoard
from psvs_sim.errors import ModelError
from psvs_sim.geometry import make_pose, matrix_to_quat_wxyz
from psvs_sim.experiments.prism.sensor import PrismCamera, add_prism_sensor
from psvs_sim.experiments.prism.views import PrismSensorConfig
from psvs_sim.validation import pose_matrix

WHITE, BLACK = 0.9, 0.04
_THIN = 0.0001
PARKED = np.array([0.0, 0.0, -10.0])


def _mat(spec, name, grey, emission=1.0):
    m = spec.add_material()
    m.name = name
    m.rgba = [grey, grey, grey, 1.0]
    m.emission = emission
    m.specular = 0.0
    m.shininess = 0.0


def _geom(body, gtype, size, pos, material):
    g = body.add_geom()
    g.type = gtype
    g.size = list(size) + [0.0] * (3 - len(size))
    g.pos = list(pos)
    g.material = material
    g.contype = 0
    g.conaffinity = 0
    return g


def _mocap(spec, name):
    b = spec.worldbody.add_body()
    b.name = name
    b.mocap = True
    b.pos = PARKED
    return b


def add_circle_board(spec, board: CircleGridBoard, name: str = "board", emission: float | None = None):
    """The circle-grid board as mocap body ``name`` (board frame of ``CircleGridBoard``). With
    ``emission`` (for lit scenes such as the PSVS bench) it gets its own materials
    ``{name}_white/_black`` of that emission; else it uses this module's unlit ones."""
    white, black = "white", "black"
    if emission is not None:
        white, black = f"{name}_white", f"{name}_black"
        _mat(spec, white, WHITE, emission)
        _mat(spec, black, BLACK, emission)
    body = _mocap(spec, name)
    bw, bh = board.size_m
    _geom(body, mujoco.mjtGeom.mjGEOM_BOX, (bw / 2, bh / 2, 0.002), (0.0, 0.0, 3 * _THIN + 0.002), white)
    cyl = mujoco.mjtGeom.mjGEOM_CYLINDER
    for c in board.centres():
        _geom(body, cyl, (board.diameter_m / 2, _THIN), (c[0], c[1], 2 * _THIN), black)
    # the reference mark: its face in the printed plane z = 0 (the circles' faces are 0.1 mm behind)
    _geom(body, cyl, (board.mark_diameter_m / 2, _THIN / 2), (0.0, 0.0, _THIN / 2), white)
    return body


def _add_edge(spec):
    body = _mocap(spec, "edge")
    box = mujoco.mjtGeom.mjGEOM_BOX
    _geom(body, box, (0.5, 0.5, 0.002), (0.5, 0.0, 0.002), "white")
    _geom(body, box, (0.5, 0.5, 0.002), (-0.5, 0.0, 0.002), "black")
    _geom(body, box, (1.0, 0.5, _THIN), (0.0, 0.55, -_THIN), "black")  # horizontal edge at y = +0.05 m


def _add_point(spec, radius_m):
    body = _mocap(spec, "point")
    _geom(body, mujoco.mjtGeom.mjGEOM_SPHERE, (radius_m,), (0.0, 0.0, 0.0), "white")


def build_spec(cfg: PrismSensorConfig, board: CircleGridBoard | None = CircleGridBoard(), edge: bool = False,
               point_radius_m: float | None = None):
    """The scene spec and the sensor's virtual views."""
    spec = mujoco.MjSpec()
    spec.visual.headlight.active = 0
    spec.visual.headlight.ambient = [0.0, 0.0, 0.0]
    spec.visual.headlight.diffuse = [0.0, 0.0, 0.0]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.visual.map.znear = 0.001
    spec.visual.map.zfar = 200.0
    _mat(spec, "white", WHITE)
    _mat(spec, "black", BLACK)
    rig = spec.worldbody.add_body()
    rig.name = "prism_rig"
    views = add_prism_sensor(spec, rig, cfg, np.eye(4))
    if board is not None:
        add_circle_board(spec, board)
    if edge:
        _add_edge(spec)
    if point_radius_m is not None:
        _add_point(spec, point_radius_m)
    return spec, views


class PrismScene:
    """Compiled scene + camera, with :meth:`place` to put a target at a camera-frame pose."""

    def __init__(self, cfg: PrismSensorConfig = PrismSensorConfig(), board: CircleGridBoard | None = CircleGridBoard(),
                 edge: bool = False, point_radius_m: float | None = None, effects=None, rng=None, exposure_dn: float = 220.0):
        self.cfg, self.board = cfg, board
        spec, self.views = build_spec(cfg, board, edge, point_radius_m)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.camera = PrismCamera(self.model, cfg, self.views, effects=effects, rng=rng, exposure_dn=exposure_dn)

    def place(self, target: str, T_cam_target) -> None:
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, target)
        if bid < 0:
            raise ModelError(f"the prism scene has no target {target!r} (built with: board, edge, point as requested)")
        T = pose_matrix(T_cam_target, f"T_cam_{target}")
        mid = self.model.body_mocapid[bid]
        self.data.mocap_pos[mid] = T[:3, 3]
        self.data.mocap_quat[mid] = matrix_to_quat_wxyz(T[:3, :3])
        mujoco.mj_forward(self.model, self.data)

    def place_at(self, target: str, x_m: float = 0.0, y_m: float = 0.0, z_m: float = 0.9) -> None:
        self.place(target, make_pose(t=[x_m, y_m, z_m]))

    def render(self, illumination):
        return self.camera.render(self.data, illumination)

    def close(self):
        self.camera.close()
