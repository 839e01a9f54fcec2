"""The constants the compiled projection and reconstruction kernels take, derived from a
configuration once: :class:`PairTerms` of eqs. 12-19 and the exact projection's
:class:`ProjectionTables` (virtual centres, plate constants, mirror faces).

Only :class:`~psvs_sim.optics.config.PSVSConfig` builds them, each in a cached property
(``pair_terms``, ``projection_tables``) of the frozen configuration; nobody else writes
into a configuration. This module takes the configuration as an argument and does not
import its class (the configuration owns what is derived here).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from psvs_sim.optics.refraction import trace_plate


class PairTerms(NamedTuple):
    """(f, cx, cy, b, B, l) of :func:`psvs_sim.optics.reconstruction.pair_point` as Python
    floats (one compiled signature): f in pixels, the principal point, the baseline b, B and
    l of the configured case (case 1: B = b + m and the right view's shift l; case 2:
    B = b + m + l, l = 0)."""

    f: float
    cx: float
    cy: float
    b: float
    B: float
    l: float


def pair_terms(config) -> PairTerms:
    """:class:`PairTerms` of ``config.case`` and its virtual centres (so it honours ``centre_model``)."""
    b = config.baseline_m
    if config.case == 1:
        o2 = config.centres_m["right"]
        B, l = o2[0] + b / 2, o2[2] + b / 2
    else:
        B, l = config.effective_baseline_m, 0.0
    cx, cy = config.principal_point
    return PairTerms(*(float(t) for t in (config.f_px, cx, cy, b, B, l)))


class Faces(NamedTuple):
    """Mirror faces unfolded onto the real camera's side of the mirrors, as arrays."""

    normal: np.ndarray  # (K, 3)
    offset: np.ndarray  # (K, 1): plane normal . x = offset
    axis_u: np.ndarray  # (K, 3)
    u_centre: np.ndarray  # (K, 1): axis_u . centre
    u_min: np.ndarray  # (K, 1)
    u_max: np.ndarray
    half_height: np.ndarray


LEFT_FACES = ("splitter", "mirror2")
RIGHT_ENTRY_FACES = ("splitter",)
RIGHT_EXIT_FACES = ("plate_back", "mirror3", "mirror4")

#: Rays of the image's corners, edges and interior must clear every face by this much for
#: the mirrors to count as serving the whole image (far more than the sub-micrometre
#: non-projectivity of the plate's exit lines between grid rays).
_SERVE_SLACK_M = 1e-4


def faces(config, names: tuple[str, ...]) -> Faces:
    """The faces ``names`` (mirror names, or ``"plate_back"``) of ``config.mirrors``."""
    by_name = {mr.name: mr for mr in config.mirrors}
    rows = []
    for name in names:
        mr = by_name["splitter" if name == "plate_back" else name]
        # Unfolded, every face crosses the real optical axis at Z = OB (Fig. 3); the
        # plate's back face lies one thickness further along its normal.
        centre = np.array([0.0, 0.0, mr.ob]) + (mr.thickness * mr.normal if name == "plate_back" else 0.0)
        rows.append((mr.normal, mr.normal @ centre, mr.axis_u, mr.axis_u @ centre, mr.u_min, mr.u_max, mr.half_height))
    normal, offset, axis_u, u_centre, u_min, u_max, half_height = (np.array(c) for c in zip(*rows))
    col = lambda a: a.reshape(-1, 1)  # noqa: E731
    return Faces(normal, col(offset), axis_u, col(u_centre), col(u_min), col(u_max), col(half_height))


def through(faces: Faces, origin, d: np.ndarray, slack: float = 0.0) -> np.ndarray:
    """(N,) True where the lines origin + t d (origin (3, N), or 0) meet every face ahead
    (t > 0) inside its rectangle shrunk by ``slack`` metres. Call inside np.errstate."""
    t = (faces.offset - faces.normal @ origin) / (faces.normal @ d)
    su = faces.axis_u @ origin + t * (faces.axis_u @ d) - faces.u_centre
    sy = np.abs(origin[1] + t * d[1])
    inside = (t > 0) & (su >= faces.u_min + slack) & (su <= faces.u_max - slack) & (sy <= faces.half_height - slack)
    return inside.all(axis=0)


class ProjectionTables(NamedTuple):
    """Per-configuration constants of the projections (:mod:`psvs_sim.optics.projection`)."""

    centres: np.ndarray  # (2, 3) virtual optical centres O1, O2 of the pinhole model
    t_left: np.ndarray  # (3, 1) translation of the left view by mirrors (1)-(2)
    t_right: np.ndarray  # (3, 1) translation of the right view by mirrors (3)-(4)
    n: np.ndarray  # (3,) plate normal (1, 0, 1)/sqrt2
    n_col: np.ndarray  # (3, 1)
    g_axis: np.ndarray  # 0-d: tan(theta_r) of the optical axis (0-d arrays are NumPy's cheapest constants)
    dp: np.ndarray  # 0-d plate thickness
    n2: np.ndarray  # 0-d index squared
    n2m1: np.ndarray
    faces: tuple[Faces, Faces, Faces] | None  # None: the mirrors serve the whole image
    unfold: tuple[np.ndarray, np.ndarray] | None  # built PSVS: (A_left, A_right) 4x4; None: the translations


def projection_tables(config) -> ProjectionTables:
    """The :class:`ProjectionTables` of ``config``; ``faces`` None when the mirrors serve every pixel."""
    n = config.plate_index
    splitter = config.mirrors[0]  # as drawn
    faces_ = (faces(config, LEFT_FACES), faces(config, RIGHT_ENTRY_FACES), faces(config, RIGHT_EXIT_FACES))
    normal = config.plate_normal if config.has_tolerances else splitter.normal
    # tan(theta_r) of the optical axis, the plate solver's first guess: sin theta_i = |n x z|
    sin_i = math.hypot(normal[0], normal[1])
    tab = ProjectionTables(
        np.array([config.centres_m["left"], config.centres_m["right"]], dtype=np.float64),
        config.left_translation_m.reshape(3, 1), config.right_translation_m.reshape(3, 1), normal,
        normal.reshape(3, 1), np.array(1.0 / math.sqrt(2 * n * n - 1.0) if not config.has_tolerances else
                                       sin_i / math.sqrt(n * n - sin_i * sin_i)),
        np.array(config.plate_thickness_built_m), np.array(n * n), np.array(n * n - 1.0), faces_,
        (config.unfolding["left"], config.unfolding["right"]) if config.has_tolerances else None,
    )
    if _mirrors_serve_image(config, splitter.normal, faces_):
        tab = tab._replace(faces=None)
    return tab


def _mirrors_serve_image(config, n_splitter: np.ndarray, faces_) -> bool:
    """True when the rays of every pixel clear every mirror face in both views: tested on
    a 65 x 49 grid over the sensor including its outer edges (-0.5 and W - 0.5). The hit
    points of the rays through O are a projective image of the sensor rectangle, so its
    corners decide; the plate's exit lines deviate from that by far less than the slack."""
    W, H = config.width_px, config.height_px
    u, v = np.meshgrid(np.linspace(-0.5, W - 0.5, 65), np.linspace(-0.5, H - 0.5, 49))
    cx, cy = config.principal_point
    d = np.vstack([(u.ravel() - cx) / config.f_px, (v.ravel() - cy) / config.f_px, np.ones(u.size)])
    entry, exit_, _ = trace_plate(d.T, n_splitter, config.plate_thickness_m, config.plate_index, (0.0, 0.0, config.splitter_distance_m))
    zero = np.zeros_like(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = through(faces_[0], zero, d, _SERVE_SLACK_M) & through(faces_[1], zero, d, _SERVE_SLACK_M)
        ok &= through(faces_[2], (exit_ - entry).T, d, _SERVE_SLACK_M)
    return bool(ok.all())
