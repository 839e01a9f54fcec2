"""Paths for the TOB's pin: the paper's trapezium piece, a circle, a 3-D curve, any polyline.

A :class:`GuidePath` is a curve in the robot base frame (metres) parameterised by arc
length ``s`` in ``[0, length]``, with the arc lengths of its *corners* (where a human
operator slows down and pauses). The operator model (:mod:`psvs_sim.teach.operator`) moves
the pin tip along it.

**The trapezium piece** (Section VI-E, Fig. 17): "a trapezium-shaped aluminum piece. It
measures b1 = 451 mm, b2 = 366 mm, and h = 45 mm". We read ``h`` as the trapezium's
*height* (the distance between its parallel sides b1 and b2), the standard meaning of
(b1, b2, h) for a trapezium (area (b1 + b2) h / 2): with h a thickness the outline would be
undetermined, and the operator drives the pin along the *edges* of the outline, which is
what Fig. 17 plots. The piece is taken isosceles (the paper gives no skew); its thickness
is not given and defaults to 10 mm (a plate). Legs: sqrt(42.5**2 + 45**2) = 61.9 mm;
perimeter 940.8 mm.

Piece frame: origin at the midpoint of the b1 edge on the top face, +x along b1, +y toward
the b2 edge, +z out of the top face. The path runs along the top face's edges from the b1
corner at piece -x. :func:`make_shape` places the piece so that this corner is at the pin
tip when the arm is at the paper's servo goal, turned (yaw pi about base z) so that b1 runs
toward base -x (over the table) and b2 is the edge nearer the robot: the taught path starts
and ends at the servo goal.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from psvs_sim.errors import ConfigError, FileFormatError, InvalidInputError
from psvs_sim.geometry import make_pose, matrix_to_quat_wxyz, rot_z, transform_points
from psvs_sim.validation import finite_array, finite_vector, positive


class GuidePath:
    """A curve through ``points(s)`` (metres, robot base frame), ``s`` the arc length.

    Built from a parametric function ``func(u)`` (u in [0, 1], vectorised, returns (N, 3))
    by tabulating arc length densely; ``points`` then evaluates ``func`` exactly at the
    parameter of each arc length, so the points lie on the curve itself.
    """

    def __init__(self, func: Callable[[np.ndarray], np.ndarray], corners_u=(), closed: bool = False, table_size: int = 8193):
        self._func = func
        # Corners are table knots: on a polyline the table is then exact (no cut corners).
        u = np.union1d(np.linspace(0.0, 1.0, table_size), np.asarray(corners_u, dtype=float))
        p = np.asarray(func(u), dtype=float)
        if p.shape != (len(u), 3) or not np.all(np.isfinite(p)):
            raise InvalidInputError("path function must return finite (N, 3) points")
        self._u = u
        self._s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        if self._s[-1] <= 1e-6:
            raise InvalidInputError("path must be longer than 1 micrometre")
        self.length = float(self._s[-1])
        self.corners = tuple(float(np.interp(c, u, self._s)) for c in corners_u)
        self.closed = bool(closed)

    def points(self, s) -> np.ndarray:
        """(N, 3) points at arc lengths ``s`` (clipped to [0, length])."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        return np.asarray(self._func(np.interp(s, self._s, self._u)), dtype=float)

    def point(self, s: float) -> np.ndarray:
        return self.points([s])[0]


def _chord_knots(points, closed: bool, what: str, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Validated (N, 3) points (the first repeated at the end when ``closed``) and their
    chord-length parameters in [0, 1]."""
    pts = finite_array(points, f"{what} points", (None, 3))
    if len(pts) < min_points:
        raise InvalidInputError(f"{what} needs at least {min_points} points, got {len(pts)}")
    if closed:
        pts = np.vstack([pts, pts[:1]])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(seg < 1e-6):
        raise InvalidInputError(f"{what} has a zero-length segment after point {int(np.argmin(seg))}")
    return pts, np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()


def polyline(points, closed: bool = False) -> GuidePath:
    """Straight segments through ``points`` ((N, 3) metres, N >= 2); every inner vertex is a corner.

    ``closed`` adds the segment back to the first point (its start is then not a corner).
    """
    # Parameter u proportional to arc length, so that vertices are exact knots.
    pts, knots = _chord_knots(points, closed, "polyline", 2)

    def func(u):
        u = np.asarray(u, dtype=float)
        return np.column_stack([np.interp(u, knots, pts[:, k]) for k in range(3)])

    return GuidePath(func, corners_u=knots[1:-1], closed=closed, table_size=2)


def smooth_curve(points, closed: bool = False) -> GuidePath:
    """A C2 cubic spline through ``points`` ((N, 3) metres; N >= 4, or >= 3 when closed), no corners.

    Chord-length parameterised; ``closed`` makes it periodic.
    """
    pts, knots = _chord_knots(points, closed, "smooth curve", 3 if closed else 4)
    spline = CubicSpline(knots, pts, bc_type="periodic" if closed else "not-a-knot")
    return GuidePath(lambda u: spline(np.asarray(u, dtype=float)), closed=closed)


def circle(centre, radius: float, start_angle_rad: float = 0.0, normal=(0.0, 0.0, 1.0)) -> GuidePath:
    """A full circle (counter-clockwise about ``normal``) of ``radius`` metres around ``centre``."""
    c = finite_vector(centre, "circle centre", 3)
    r = positive(radius, "circle radius")
    e1, e2 = _plane_axes(normal)

    def func(u):
        a = start_angle_rad + 2.0 * np.pi * np.asarray(u, dtype=float)
        return c + r * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)

    return GuidePath(func, closed=True)


def saddle_curve(centre, radius: float, amplitude: float, start_angle_rad: float = 0.0) -> GuidePath:
    """The 3-D curve of our choice: a closed "saddle" loop (x, y, z) = c + (r cos w, r sin w, a sin 2w).

    Its height goes up and down twice per turn, so the TOB moves in all three axes at once
    (a welding seam on a curved surface). ``w`` runs from ``start_angle_rad`` once around.
    """
    c = finite_vector(centre, "curve centre", 3)
    r = positive(radius, "curve radius")
    a = float(finite_array(amplitude, "curve amplitude", ()))

    def func(u):
        w = start_angle_rad + 2.0 * np.pi * np.asarray(u, dtype=float)
        return c + np.column_stack([r * np.cos(w), r * np.sin(w), a * np.sin(2.0 * w)])

    return GuidePath(func, closed=True)


def _plane_axes(normal) -> tuple[np.ndarray, np.ndarray]:
    n = finite_vector(normal, "circle normal", 3)
    if np.linalg.norm(n) < 1e-9:
        raise InvalidInputError("circle normal must not be zero")
    n = n / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = helper - (helper @ n) * n
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


class TrapeziumPiece:
    """The aluminium piece of Fig. 17: an isosceles trapezium plate (lengths in metres)."""

    def __init__(self, b1: float = 0.451, b2: float = 0.366, h: float = 0.045, thickness: float = 0.010):
        self.b1 = positive(b1, "trapezium b1")
        self.b2 = positive(b2, "trapezium b2")
        self.h = positive(h, "trapezium h")
        self.thickness = positive(thickness, "trapezium thickness")

    def corners(self) -> np.ndarray:
        """(4, 3) top-face corners in the piece frame, counter-clockwise from (+b1/2, 0)."""
        b1, b2, h = self.b1 / 2, self.b2 / 2, self.h
        return np.array([[b1, 0.0, 0.0], [b2, h, 0.0], [-b2, h, 0.0], [-b1, 0.0, 0.0]])

    def edge_path(self, T_base_piece: np.ndarray) -> GuidePath:
        """The top face's edges as a closed path from the corner (-b1/2, 0): along b1, up a leg, back along b2, down."""
        c = self.corners()
        pts = np.vstack([c[3], c[0], c[1], c[2]])
        return polyline(transform_points(T_base_piece, pts), closed=True)

    @property
    def start_corner(self) -> np.ndarray:
        """Where :meth:`edge_path` starts, in the piece frame."""
        return self.corners()[3]

    @property
    def perimeter(self) -> float:
        return self.b1 + self.b2 + 2.0 * float(np.hypot((self.b1 - self.b2) / 2, self.h))

    def add_to_spec(self, spec, T_base_piece: np.ndarray, name: str = "trapezium_piece"):
        """Add the piece (a static, non-colliding mesh prism, geom group 0) to a ``mujoco.MjSpec``.

        The robot base frame is MuJoCo's world frame (the psvs_sim convention). Returns the body.
        """
        top = self.corners()
        bottom = top - [0.0, 0.0, self.thickness]
        mesh = spec.add_mesh()
        mesh.name = f"{name}_mesh"
        mesh.uservert = np.vstack([top, bottom]).ravel().tolist()
        body = spec.worldbody.add_body()
        body.name = name
        body.pos = T_base_piece[:3, 3].tolist()
        body.quat = matrix_to_quat_wxyz(T_base_piece[:3, :3]).tolist()
        geom = body.add_geom()
        geom.name = f"{name}_geom"
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = mesh.name
        geom.contype = 0
        geom.conaffinity = 0
        geom.group = 0
        geom.rgba = [0.75, 0.77, 0.80, 1.0]
        return body


def piece_pose_at(start_point, piece: TrapeziumPiece, yaw_rad: float = np.pi) -> np.ndarray:
    """Pose of a horizontal ``piece`` whose path start corner is at ``start_point`` (m), turned by ``yaw_rad`` about base z.

    The default yaw (pi) points the piece's +x (along b1) at base -x and its +y (toward b2) at
    base -y: for a start point in front of the robot (base +y), the shorter edge is the one
    nearer the robot.
    """
    p = finite_vector(start_point, "piece start point", 3)
    R = rot_z(float(yaw_rad))
    return make_pose(R, p - R @ piece.start_corner)


#: Shapes ``psvs-sim teach --shape`` knows, with their size parameters (metres).
SHAPES = ("trapezium", "circle", "curve")
CIRCLE_RADIUS_M = 0.15
CURVE_RADIUS_M = 0.15
CURVE_AMPLITUDE_M = 0.04


class UserShape:
    """A user's path for the pin: points (N, 3) in metres as offsets from the start point.

    The path runs from the start point (offset 0, added when the first point is not 0)
    through the points: straight segments with corners (``smooth=False``) or a C2 spline
    (``smooth=True``); ``closed`` returns to the start.
    """

    def __init__(self, offsets_m, smooth: bool = False, closed: bool = False):
        pts = finite_array(offsets_m, "user path points", (None, 3))
        if len(pts) == 0 or np.linalg.norm(pts[0]) > 1e-9:
            pts = np.vstack([np.zeros(3), pts])
        self.offsets_m, self.smooth, self.closed = pts, bool(smooth), bool(closed)

    def path(self, start_point) -> GuidePath:
        pts = self.offsets_m + finite_vector(start_point, "start point", 3)
        return smooth_curve(pts, self.closed) if self.smooth else polyline(pts, self.closed)

    def to_dict(self) -> dict:
        return {"offsets_mm": (self.offsets_m * 1000.0).tolist(), "smooth": self.smooth, "closed": self.closed}


def load_points_csv(path, smooth: bool = False, closed: bool = False) -> UserShape:
    """A :class:`UserShape` from a CSV file with a header naming ``x_mm, y_mm, z_mm`` (offsets from the start)."""
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise FileFormatError(f"{path}: empty file; expected a header x_mm,y_mm,z_mm and one point per line")
    header = [h.strip() for h in rows[0]]
    cols = []
    for key in ("x_mm", "y_mm", "z_mm"):
        if key not in header:
            raise FileFormatError(f"{path}: header must name x_mm, y_mm and z_mm (millimetres); missing {key!r}")
        cols.append(header.index(key))
    pts = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        try:
            xyz = [float(row[c]) for c in cols]
        except (IndexError, ValueError):
            raise FileFormatError(f"{path}: line {line}: x_mm, y_mm, z_mm must be numbers, got {row}") from None
        if not np.all(np.isfinite(xyz)):
            raise FileFormatError(f"{path}: line {line}: non-finite coordinate {xyz}")
        pts.append(xyz)
    if not pts:
        raise FileFormatError(f"{path}: no points after the header")
    try:
        return UserShape(np.array(pts) / 1000.0, smooth=smooth, closed=closed)
    except InvalidInputError as exc:
        raise FileFormatError(f"{path}: {exc}") from None


def make_shape(shape, start_point) -> tuple[GuidePath, TrapeziumPiece | None, np.ndarray | None]:
    """A shape whose path starts at ``start_point``: (path, piece or None, T_base_piece or None).

    ``shape`` is a :class:`UserShape` or one of the names (closed loops, back to the start):

    * ``trapezium``: the Fig. 17 piece's edges from a b1 corner (:class:`TrapeziumPiece`, :func:`piece_pose_at`).
    * ``circle``: a horizontal circle of radius 150 mm, centre 150 mm toward the robot (base -y).
    * ``curve``: :func:`saddle_curve`, radius 150 mm, height amplitude 40 mm, centre 150 mm toward
      the robot (the arm is near full stretch at the goal: shapes extend toward the base).
    """
    p = finite_vector(start_point, "start point", 3)
    if isinstance(shape, UserShape):
        return shape.path(p), None, None
    if shape == "trapezium":
        piece = TrapeziumPiece()
        T = piece_pose_at(p, piece)
        return piece.edge_path(T), piece, T
    if shape == "circle":
        return circle(p - [0.0, CIRCLE_RADIUS_M, 0.0], CIRCLE_RADIUS_M, start_angle_rad=np.pi / 2), None, None
    if shape == "curve":
        return saddle_curve(p - [0.0, CURVE_RADIUS_M, 0.0], CURVE_RADIUS_M, CURVE_AMPLITUDE_M, np.pi / 2), None, None
    raise ConfigError(f"shape must be one of {list(SHAPES)}, got {shape!r}")
