"""Rendered experiments that check the sensor against the optics (used by the tests,
``scripts/overlap_experiment.py`` and the report):

* :func:`led_residuals`: rendered LED blob centroids vs the exact projection over random
  TOB poses in the working volume, split into the rendering error (rendered vs the
  pinhole model the renderer implements) and the model error (pinhole vs exact: the
  single-centre approximation of the refracting plate, right view only).
* :func:`overlap_experiment`: Section VI-C, the 98 x 68 mm plate with b = 98 mm.
* :func:`first_common_view_distance`: where an on-axis point first appears in both
  rendered views (eq. 5).

The blob centroid here is the plain intensity-weighted centroid of a thresholded
connected component, enough to measure the renderer; the perception layer has the
real detector.
"""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from psvs_sim.geometry import make_pose, state_to_pose, transform_points
from psvs_sim.optics.projection import project_exact, project_pinhole
from psvs_sim.sensor.bench_scene import BenchScene, build_bench_spec
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sensor.ground_truth import led_pixels
from psvs_sim.sensor.plate_pinhole import project
from psvs_sim.sensor.psvs_rig import view_pinhole
from psvs_sim.targets import IronPlate, LedTarget

#: The working volume of the paper's accuracy tests (Table I): 400-1300 mm.
WORKING_DEPTH_MM = (400.0, 1300.0)


def blob_centroids(image: np.ndarray, threshold: int = 40, margin_px: int = 3) -> np.ndarray:
    """(N, 2) intensity-weighted centroids (u, v) of the connected blobs >= ``threshold``.

    Each blob's weights are the image minus its local background (the median of a ring
    ``margin_px`` to ``2 margin_px`` outside it), over the blob grown by ``margin_px``: the
    faint rim of a smooth LED glow and the antialiased edge pixels of a disc carry its
    sub-pixel position, and the plate under it must not.
    """
    n, labels, stats, _ = cv2.connectedComponentsWithStats((image >= threshold).astype(np.uint8), connectivity=8)
    img = image.astype(np.float64)
    m = margin_px
    grow, ring = (cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1)) for k in (m, 2 * m))
    out = np.empty((n - 1, 2))
    for lab in range(1, n):
        x, y, w, h, _ = stats[lab]
        x0, y0 = max(x - 2 * m, 0), max(y - 2 * m, 0)
        x1, y1 = min(x + w + 2 * m, image.shape[1]), min(y + h + 2 * m, image.shape[0])
        own = (labels[y0:y1, x0:x1] == lab).astype(np.uint8)
        support = cv2.dilate(own, grow).astype(bool)
        outer = cv2.dilate(own, ring).astype(bool) & ~support & (labels[y0:y1, x0:x1] == 0)
        patch = img[y0:y1, x0:x1]
        wgt = np.where(support, np.maximum(patch - np.median(patch[outer]), 0.0), 0.0)
        vv, uu = np.mgrid[y0:y1, x0:x1]
        out[lab - 1] = (wgt * uu).sum() / wgt.sum(), (wgt * vv).sum() / wgt.sum()
    return out


def random_tob_poses(config, n: int, seed: int = 0, target=None, margin_px: float = 12.0) -> list[np.ndarray]:
    """``n`` TOB poses (T_cam_tob) in the working volume, every LED visible in both views
    at least ``margin_px`` from the image border (a blob cut by the border has a biased
    centroid; 12 px exceeds an LED's image radius, 9 px at 400 mm).

    Depth uniform in 400-1300 mm, lateral offsets up to 12 % of the depth, tilts up to 20
    degrees about x and y and 30 degrees about z.
    """
    target = target or LedTarget()
    rng = np.random.default_rng(seed)
    poses = []
    while len(poses) < n:
        z = rng.uniform(*WORKING_DEPTH_MM)
        state = [*(rng.uniform(-0.12, 0.12, 2) * z), z, *rng.uniform(-20, 20, 2), rng.uniform(-30, 30)]
        T = state_to_pose(state)
        proj = led_pixels(config, T, target)
        uv = proj.uv
        inside = (uv >= margin_px).all() and (uv[..., 0] <= config.width_px - 1 - margin_px).all() and (
            uv[..., 1] <= config.height_px - 1 - margin_px).all()
        if proj.visible.all() and inside:
            poses.append(T)
    return poses


def _built_pinhole(config, K, T_cam_view, points) -> np.ndarray:
    """(N, 2) pixels of a built PSVS's drawn view: the pinhole (K, T_cam_view) and the
    remap's lens model (``lens_remap``: OpenCV's distortion about the view's pinhole)."""
    R = T_cam_view[:3, :3].T
    uv, _ = cv2.projectPoints(np.asarray(points, float), cv2.Rodrigues(R)[0], -R @ T_cam_view[:3, 3], K, config.opencv_distortion)
    return uv.reshape(-1, 2)


def led_residuals(config, n_poses: int = 60, seed: int = 0, msaa_samples: int = 0) -> dict:
    """Rendered LED centroids vs exact and pinhole projections (pixels), per view.

    ``msaa_samples``: multisampling of the render (0 = the lean default; the LEDs' glows
    have no hard edge, and multisampling leaves their centroids unchanged to 1e-3 px).
    Returns arrays of per-LED residual norms, shape (2 views, n_poses * 3):
    ``rendered_vs_exact``, ``rendered_vs_pinhole`` (the rendering error: rendered vs the
    pinhole the renderer draws, see ``psvs_rig.view_pinhole``), ``pinhole_vs_exact`` (that
    pinhole's model error of the plate) and ``config_pinhole_vs_exact`` (the error of the
    shared-K pinhole of ``project_pinhole``, which the paper's equations assume).
    """
    spec = build_bench_spec(config)
    spec.visual.quality.offsamples = int(msaa_samples)
    scene = BenchScene(config, spec=spec)
    res = {k: [[], []] for k in ("rendered_vs_exact", "rendered_vs_pinhole", "pinhole_vs_exact", "config_pinhole_vs_exact")}
    drawn = [view_pinhole(config, view) for view in ("left", "right")]
    with ComplexCamera(scene.model, config, effects=SensorEffects.noiseless()) as cam:
        for T in random_tob_poses(config, n_poses, seed, scene.led_target):
            scene.place("tob", T)
            frame = cam.render(scene.data, views=True, tob="tob")
            leds = transform_points(T, scene.led_target.led_positions())
            shared = project_pinhole(config, leds).uv
            for vi, img in enumerate((frame.left, frame.right)):
                K, T_cam_view = drawn[vi]
                pin = project(K, T_cam_view[:3, 3], leds) if config.is_ideal else _built_pinhole(config, K, T_cam_view, leds)
                blobs = blob_centroids(img)
                if len(blobs) != 3:
                    raise AssertionError(f"expected 3 LED blobs in view {vi} at pose {T.tolist()}, found {len(blobs)}")
                exact = frame.leds.uv[vi]
                got = blobs[[int(np.argmin(np.linalg.norm(blobs - e, axis=1))) for e in exact]]
                res["rendered_vs_exact"][vi] += list(np.linalg.norm(got - exact, axis=1))
                res["rendered_vs_pinhole"][vi] += list(np.linalg.norm(got - pin, axis=1))
                res["pinhole_vs_exact"][vi] += list(np.linalg.norm(pin - exact, axis=1))
                res["config_pinhole_vs_exact"][vi] += list(np.linalg.norm(shared[vi] - exact, axis=1))
    return {k: np.array(v) for k, v in res.items()}


def _plate_edges(img: np.ndarray, threshold: float) -> tuple[float, float]:
    """(left, right) edge of the bright plate along the rows through its middle, in
    pixels (edge = boundary between the last dark and first bright pixel, median of rows)."""
    rows = np.nonzero((img >= threshold).sum(axis=1) > 3)[0]
    mid = rows[len(rows) // 4: 3 * len(rows) // 4 + 1]
    lefts, rights = [], []
    for r in mid:
        cols = np.nonzero(img[r] >= threshold)[0]
        lefts.append(cols[0] - 0.5)
        rights.append(cols[-1] + 0.5)
    return float(np.median(lefts)), float(np.median(rights))


def overlap_experiment(config, distances_mm=tuple(range(500, 1300, 100)), plate: IronPlate = IronPlate()) -> list[dict]:
    """Section VI-C: the plate, centred on the optical axis with its long side along X, at
    each distance (of its face from O). For each: the left view's plate starts at
    ``left_edge_px`` (its edge nearest the image centre), the right view's ends at
    ``right_edge_px``; ``gap_px = left_edge - right_edge`` (> 0 a gap, < 0 an overlap),
    with the pinhole and exact predictions of the same edges."""
    scene = BenchScene(config, plate=plate)
    rows = []
    half = plate.width_m / 2
    with ComplexCamera(scene.model, config, effects=SensorEffects.noiseless()) as cam:
        for z_mm in distances_mm:
            z = z_mm / 1000.0
            scene.place("iron_plate", make_pose(t=[0.0, 0.0, z]))
            frame = cam.render(scene.data, views=True)
            level = 0.5 * max(frame.left.max(), 1)
            left_edge = _plate_edges(frame.left, level)[0]
            right_edge = _plate_edges(frame.right, level)[1]
            # The facing edges are the plate's -x edge in the left view, +x edge in the right.
            edges = np.array([[-half, 0.0, z], [half, 0.0, z]])
            pin, ex = project_pinhole(config, edges), project_exact(config, edges)
            rows.append({
                "distance_mm": float(z_mm),
                "left_edge_px": left_edge,
                "right_edge_px": right_edge,
                "gap_px": left_edge - right_edge,
                "gap_pinhole_px": float(pin.uv[0, 0, 0] - pin.uv[1, 1, 0]),
                "gap_exact_px": float(ex.uv[0, 0, 0] - ex.uv[1, 1, 0]),
            })
    return rows


def first_common_view_distance(config, tol_m: float = 2e-5) -> dict:
    """Bisect the depth at which a point on the optical axis first appears in each rendered
    view (each view's field of view widens with depth; eq. 5 predicts where they meet).

    The probe is a thin emissive card 20 mm wide whose edge lies on the optical axis and
    which extends away from the view's own axis, so the on-axis edge is the first part of it
    to enter the view. It "appears" when it covers the centre of the outermost pixel
    column. Returns depths in metres: ``left``, ``right``, ``both`` (the larger), and the
    pinhole predictions ``{view}_predicted`` of the same event.
    """
    spec = build_bench_spec(config)
    body = spec.worldbody.add_body()
    body.name = "probe"
    body.mocap = True
    mat = spec.add_material()
    mat.name = "probe_mat"
    mat.emission = 1.0
    mat.rgba = [1, 1, 1, 1]
    half = 0.010
    g = body.add_geom()
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = [half, half, 1e-5]
    g.material = "probe_mat"
    g.contype = g.conaffinity = 0
    scene = BenchScene(config, spec=spec)
    out = {}
    with ComplexCamera(scene.model, config, effects=SensorEffects.noiseless()) as cam:
        for vi, (view, side) in enumerate((("left", 1.0), ("right", -1.0))):
            def visible(z):
                scene.place("probe", make_pose(t=[side * half, 0.0, z]))
                f = cam.render(scene.data, views=True)
                return (f.left, f.right)[vi].max() > 128

            a, b = config.housing_front_m + 0.005, 2.0
            while b - a > tol_m:
                mid = 0.5 * (a + b)
                a, b = (a, mid) if visible(mid) else (mid, b)
            out[view] = 0.5 * (a + b)
    out["both"] = max(out["left"], out["right"])
    cx, f = config.K[0, 2], config.f_px
    for view, c in config.centres_m.items():
        # Pinhole: the on-axis edge at the centre of the outermost column, (W - 1) - cx
        # to the right of the principal point (left view) or cx to its left (right view).
        reach = (config.width_px - 1 - cx) if view == "left" else cx
        out[f"{view}_predicted"] = float(f * abs(c[0]) / reach + c[2])
    return out
