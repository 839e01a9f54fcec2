"""The complex camera renders exactly the two virtual cameras and blends them per eq. 1."""

import copy
import multiprocessing

import cv2
import mujoco
import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError, ModelError
from psvs_sim.geometry import invert_pose, make_pose, rot_x, rot_z, state_to_pose
from psvs_sim.optics.complex_image import blend
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.sensor import complex_camera
from psvs_sim.sensor.bench_scene import BenchScene, build_bench_spec
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects


def _single_view(bench, name):
    """Independent truth: one plain mujoco.Renderer render of a camera, PSVS visuals hidden."""
    opt = mujoco.MjvOption()
    opt.geomgroup[2] = opt.geomgroup[3] = 0
    with mujoco.Renderer(bench.model, bench.config.height_px, bench.config.width_px) as r:
        r.update_scene(bench.data, name, opt)
        return r.render()


@pytest.fixture
def scene_with_targets(bench):
    bench.place("tob", state_to_pose([10, -20, 600, 5, -10, 15]))
    bench.place("pattern", state_to_pose([0, 90, 900, 0, 0, 0]))
    yield bench
    bench.park("tob")
    bench.park("pattern")


def test_side_by_side_views_equal_single_renders_of_each_camera(scene_with_targets, camera):
    frame = camera.render(scene_with_targets.data, views=True)
    for view, img in (("left", frame.left), ("right", frame.right)):
        truth = cv2.cvtColor(_single_view(scene_with_targets, f"psvs_{view}"), cv2.COLOR_RGB2GRAY)
        # Identical but for rounding in the LEDs' textured, blended glows (the stereo pass
        # filters their texture in its own half-viewport): 2 pixels by 1 DN, measured.
        diff = np.abs(img.astype(int) - truth)
        assert diff.max() <= 1 and np.count_nonzero(diff) <= 10, view
    # Both views see the TOB, at different places (the right one moved by the baseline).
    assert not np.array_equal(frame.left, frame.right)


def test_complex_image_is_eq1_of_the_views_with_light_sources_saturated(scene_with_targets, camera):
    # The TOB's LEDs stay below full scale (target_models.LED_PEAK): a light source that
    # clips is made here by turning their material up tenfold and opaque (glowing squares).
    model = scene_with_targets.model
    mat = model.material("tob_led_mat").id
    frame = camera.render(scene_with_targets.data, views=True)
    assert 100 < max(frame.left.max(), frame.right.max()) < 255  # the LEDs' glows do not clip ...
    assert np.array_equal(frame.image, blend(frame.left, frame.right, camera.k))  # ... and blend per eq. 1
    emission, rgba = model.mat_emission[mat].copy(), model.mat_rgba[mat].copy()
    model.mat_emission[mat], model.mat_rgba[mat, 3] = 10 * emission, 1.0
    try:
        frame = camera.render(scene_with_targets.data, views=True)
    finally:
        model.mat_emission[mat], model.mat_rgba[mat] = emission, rgba
    expected = blend(frame.left, frame.right, camera.k)
    clipped = (frame.left == 255) | (frame.right == 255)
    assert clipped.sum() > 20  # a light source clips in the views ...
    assert np.all(frame.image[clipped] == 255)  # ... and saturates the complex image
    assert np.array_equal(frame.image[~clipped], expected[~clipped])
    assert frame.image.dtype == np.uint8 and frame.image.shape == (480, 640)


def test_opencv_blend_matches_reference_up_to_exact_ties():
    rng = np.random.default_rng(1)
    a, b = (rng.integers(0, 255, (60, 80), dtype=np.uint8) for _ in range(2))
    for k in (0.5, 0.3):
        fast = cv2.addWeighted(a, k, b, 1 - k, 1e-3)
        exact = k * a.astype(float) + (1 - k) * b
        tie = np.abs(exact - np.floor(exact) - 0.5) < 1e-6
        assert np.array_equal(fast[~tie], blend(a, b, k)[~tie])
        assert np.all(np.abs(fast.astype(int) - blend(a, b, k)) <= 1)
    assert np.array_equal(cv2.addWeighted(a, 0.5, b, 0.5, 1e-3), blend(a, b, 0.5))


def test_rgb_mode_returns_colour_and_red_leds(bench, config):
    bench.place("tob", state_to_pose([0, 0, 500, 0, 0, 0]))
    try:
        with ComplexCamera(bench.model, config, effects=SensorEffects.noiseless(), rgb=True) as cam:
            frame = cam.render(bench.data, views=True)
        truth = _single_view(bench, "psvs_left")
        assert frame.image.shape == (480, 640, 3) and np.array_equal(frame.left, truth)
        lit = frame.left.sum(-1) > 0
        plate = frame.left[lit & (frame.left.max(-1) < 60)]
        leds = frame.left[frame.left.max(-1) >= 60]
        assert plate.size > 100 * leds.size // 3 and leds.size  # a dark plate ...
        peak = frame.left.reshape(-1, 3)[np.argmax(frame.left[..., 0])]
        assert 200 < peak[0] < 255 and peak[0] > peak[1] > peak[2]  # ... and red LEDs, below full scale
    finally:
        bench.park("tob")


def test_renderer_is_created_lazily_and_the_camera_pickles_to_a_spawned_worker(bench, config):
    cam = ComplexCamera(bench.model, config, effects=SensorEffects.noiseless())
    assert cam._gl is None  # nothing GL before the first render: safe to fork
    bench.place("tob", state_to_pose([0, 0, 700, 0, 0, 0]))
    try:
        parent = cam.render(bench.data).image
        with multiprocessing.get_context("spawn").Pool(1) as pool:
            child = pool.apply(_render_in_child, (cam, bench.data))
        assert np.array_equal(child, parent)
    finally:
        cam.close()
        bench.park("tob")


def _render_in_child(cam, data):
    return cam.render(data).image


def test_camera_and_target_poses_from_the_model(bench, camera):
    T = state_to_pose([30, -15, 640, 10, 20, -5])
    bench.place("tob", T)
    try:
        assert np.allclose(camera.camera_pose_world(bench.data), bench.T_world_cam(), atol=1e-12)
        assert np.allclose(camera.tob_pose_cam(bench.data), T, atol=1e-9)
        frame = camera.render(bench.data, tob="tob")
        assert frame.leds.uv.shape == (2, 3, 2) and frame.leds.visible.all()
    finally:
        bench.park("tob")


def test_rig_moves_the_camera_with_it(bench, camera, config):
    T_world_flange = state_to_pose([100, 50, -30, 5, 0, 10])
    bench.set_rig_pose(T_world_flange)
    try:
        assert np.allclose(camera.camera_pose_world(bench.data), T_world_flange @ config.T_flange_cam, atol=1e-9)
    finally:
        bench.set_rig_pose(invert_pose(config.T_flange_cam))


def test_missing_cameras_and_bodies_are_named(bench, config, camera):
    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    with pytest.raises(ModelError, match="no camera named 'psvs_left'"):
        ComplexCamera(model, config)
    with pytest.raises(ModelError, match="no body named 'nope'"):
        camera.tob_pose_cam(bench.data, "nope")
    with pytest.raises(ModelError, match="no mocap body named 'nope'"):
        bench.place("nope", np.eye(4))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(InvalidInputError, match="non-finite"):
        bench.place("tob", bad)


def test_float_path_with_effects_agrees_with_the_exact_path(scene_with_targets, camera, config):
    exact = camera.render(scene_with_targets.data).image.astype(int)
    fx = SensorEffects(read_noise_dn=0.0, electrons_per_dn=None, gain=1.0, blur_sigma_px=0.0, ambient_dn=5.0)
    with ComplexCamera(scene_with_targets.model, config, effects=fx) as cam:
        lifted = cam.render(scene_with_targets.data).image.astype(int)
    assert np.all(np.abs(lifted - np.minimum(exact + 5, 255)) <= 1)
    with ComplexCamera(scene_with_targets.model, config, rng=4) as cam:  # the default sensor noise
        noisy = cam.render(scene_with_targets.data).image.astype(int)
        again = ComplexCamera(scene_with_targets.model, config, rng=4).render(scene_with_targets.data).image
    assert np.array_equal(noisy, again)  # seeded
    assert np.all(noisy[exact == 255] == 255)  # LEDs stay saturated under noise
    dark = exact == 0
    # Background: ambient 2 DN, read noise 1 DN and shot noise of 2 DN at 40 e-/DN.
    assert noisy[dark].mean() == pytest.approx(2.0, abs=0.1)
    assert noisy[dark].std() == pytest.approx(np.sqrt(1.0 + 2.0 / 40.0 + 1 / 12), abs=0.15)


@pytest.fixture(scope="module")
def floor_bench(config):
    return floor_bench_scene(config)


def floor_bench_scene(config):
    """The bench on a textured floor under a sky: a crate standing on the floor, a shelf
    hovering above it. +Y is down in the bench world: the floor lies 0.25 m below the
    camera, facing it. As in a robot world, the model lists the floor (a world-body geom)
    before everything else.
    """
    spec = build_bench_spec(config)
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.3, 0.5, 0.7], rgb2=[0, 0, 0], width=64, height=64)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.6, 0.6, 0.6], rgb2=[0.3, 0.3, 0.3], mark=mujoco.mjtMark.mjMARK_EDGE,
                     markrgb=[0.8, 0.8, 0.8], width=64, height=64)
    grid = spec.add_material(name="grid", texrepeat=[4, 4], texuniform=True)
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], pos=[0, 0.25, 0],
                            quat=[np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0], material="grid")
    spec.worldbody.add_geom(name="shelf", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.02, 0.2], pos=[-0.25, 0.15, 0.9],
                            rgba=[0.3, 0.5, 0.3, 1])  # 8 cm clear of the floor
    spec.worldbody.add_geom(name="crate", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.15, 0.1, 0.1], pos=[0.1, 0.15, 0.8],
                            rgba=[0.6, 0.5, 0.4, 1])  # its bottom face on the floor
    spec.worldbody.add_light(type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, dir=[0, 1, 0.3], diffuse=[0.5, 0.5, 0.5])
    bench = BenchScene(config, spec=spec)
    bench.place("tob", state_to_pose([10, -20, 600, 5, -10, 15]))
    return bench


def _look_down(bench, config, deg):
    """Tilt the rig down by ``deg`` (and pan a third of it) about the real camera's centre."""
    T_world_cam = make_pose(rot_x(np.radians(-deg)) @ rot_z(np.radians(deg / 3)))
    bench.set_rig_pose(T_world_cam @ invert_pose(config.T_flange_cam))


def test_a_plane_moves_behind_the_geoms_clear_of_it_with_every_field(floor_bench):
    model, data = floor_bench.model, floor_bench.data
    scn = mujoco.MjvScene(model, maxgeom=1000)
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, mujoco.MjvCamera(), mujoco.mjtCatBit.mjCAT_ALL, scn)
    n = scn.ngeom
    before = [copy.copy(g) for g in scn.geoms[:n]]
    names = [model.geom(g.objid).name for g in before]
    assert names[:3] == ["floor", "shelf", "crate"]  # MuJoCo's order: the floor first
    complex_camera._draw_planes_late(scn.geoms, n)
    # The floor moves behind the hovering shelf, not behind the crate that stands on it.
    expected = [before[1], before[0]] + before[2:]
    fields = [f for f in dir(mujoco.MjvGeom()) if not f.startswith("_")]
    for got, want in zip(scn.geoms[:n], expected):
        for field in fields:
            assert np.array_equal(getattr(got, field), getattr(want, field)), field


def test_late_planes_and_a_hidden_sky_leave_the_picture_unchanged(floor_bench, config, monkeypatch):
    skipped = []
    with ComplexCamera(floor_bench.model, config, effects=SensorEffects.noiseless(), rgb=True) as cam:
        for deg in (0, 9, 12, 21, 45, 80):  # from the horizon in view to the floor filling it
            _look_down(floor_bench, config, deg)
            fast = cam.render(floor_bench.data, views=True)
            skipped.append(cam._scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] == 0)
            # Truth: the same renderer drawing MuJoCo's own order and always the skybox.
            with monkeypatch.context() as m:
                m.setattr(complex_camera, "_draw_planes_late", lambda geoms, ngeom: None)
                m.setattr(complex_camera, "_sky_hidden", lambda *args: False)
                truth = cam.render(floor_bench.data, views=True)
            assert np.array_equal(fast.left, truth.left) and np.array_equal(fast.right, truth.right), deg
        _look_down(floor_bench, config, 0)
        level_frame = cam.render(floor_bench.data, views=True, tob="tob")
        level = level_frame.left
    assert not skipped[0] and skipped[-1]  # the sky is drawn while in view, skipped once hidden
    # Not a trivial scene: textured floor, the TOB's LED glows (blended), the sky's gradient.
    gray = cv2.cvtColor(level, cv2.COLOR_RGB2GRAY)
    assert len(np.unique(gray[-60:, :200])) > 5
    v, u = np.mgrid[: gray.shape[0], : gray.shape[1]]
    at_leds = np.any([np.hypot(u - a, v - b) < 8 for a, b in level_frame.leds.uv[0]], axis=0)
    assert np.count_nonzero(gray[at_leds] > 180) > 20
    assert gray[:20].min() > 50 and np.ptp(gray[:20]) < 30


def test_the_lens_remap_of_an_undistorting_lens_is_the_identity():
    """A lens model whose distortion vanishes (k1 = 1e-300) goes through the remap: every
    map entry lands on its own pixel centre (no half-pixel shift, no flip), so the image is
    the plain pinhole render bit for bit."""
    images = []
    for config in (PSVSConfig(), PSVSConfig(lens_distortion=(1e-300, 0.0, 0.0, 0.0, 0.0))):
        scene = BenchScene(config)
        scene.place("tob", make_pose(t=[0.01, -0.02, 0.6]))
        with ComplexCamera(scene.model, config, effects=SensorEffects.noiseless()) as cam:
            images.append(cam.render(scene.data, views=True))
    assert images[1].left is not None and images[0].image.max() > 50
    for a, b in ((images[0].image, images[1].image), (images[0].left, images[1].left), (images[0].right, images[1].right)):
        assert np.array_equal(a, b)


def test_the_noise_drawn_on_the_cameras_thread_is_the_noise_drawn_in_line(scene_with_targets, config, monkeypatch):
    from concurrent.futures import Future

    class InLine:  # an executor that runs each task in the calling thread at once
        def __init__(self, *args, **kwargs):
            pass

        def submit(self, fn, *args):
            done = Future()
            done.set_result(fn(*args))
            return done

        def shutdown(self):
            pass

    with ComplexCamera(scene_with_targets.model, config, rng=np.random.default_rng(8)) as cam:
        threaded = [cam.render(scene_with_targets.data).image for _ in range(2)]
        assert cam._noise is not None
    assert cam._noise is None  # closed with the camera
    monkeypatch.setattr(complex_camera, "ThreadPoolExecutor", InLine)
    with ComplexCamera(scene_with_targets.model, config, rng=np.random.default_rng(8)) as cam:
        assert all(np.array_equal(cam.render(scene_with_targets.data).image, want) for want in threaded)
    assert not np.array_equal(*threaded)  # a new field per image


def _gl_window_coords(eye, aspect, width, height, points):
    """Independent truth: OpenGL's glFrustum matrix, the perspective divide and the viewport
    transform (window x from the left, y from the bottom)."""
    forward, up = np.asarray(eye.forward, float), np.asarray(eye.up, float)
    right = np.cross(forward, up)
    view = np.eye(4)
    view[:3, :3] = np.stack([right, up, -forward])
    view[:3, 3] = -view[:3, :3] @ np.asarray(eye.pos, float)
    n, f = eye.frustum_near, eye.frustum_far
    half = 0.5 * aspect * (eye.frustum_top - eye.frustum_bottom)
    l, r, b, t = eye.frustum_center - half, eye.frustum_center + half, eye.frustum_bottom, eye.frustum_top
    proj = np.array([[2 * n / (r - l), 0, (r + l) / (r - l), 0], [0, 2 * n / (t - b), (t + b) / (t - b), 0],
                     [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)], [0, 0, -1, 0]])
    clip = (proj @ view @ np.c_[points, np.ones(len(points))].T).T
    ndc = clip[:, :2] / clip[:, 3:]
    return (ndc[:, 0] + 1) * width / 2, (ndc[:, 1] + 1) * height / 2


def test_the_lit_box_holds_the_bright_spheres_and_little_more():
    eye = mujoco.MjvGLCamera()
    eye.pos, eye.forward, eye.up = [0.1, -0.2, 0.3], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]
    eye.frustum_near, eye.frustum_far, eye.frustum_bottom, eye.frustum_top = 0.01, 10.0, -0.004, 0.005
    eye.frustum_center = 0.0007
    centres, radii = np.array([[0.15, 0.6, 0.35], [0.0, 0.9, 0.2]]), np.array([0.02, 0.01])
    rng = np.random.default_rng(0)
    box = complex_camera._lit_box(eye, 640 / 480, 640, 480, centres, radii)
    # points filling the spheres' cubes, their corners included
    inside = np.concatenate([c + r * np.concatenate([complex_camera._CUBE, rng.uniform(-1, 1, (2000, 3))])
                             for c, r in zip(centres, radii)])
    u, v = _gl_window_coords(eye, 640 / 480, 640, 480, inside)
    x0, y0, x1, y1 = box
    assert x0 <= u.min() - 1 and u.max() + 1 <= x1 and y0 <= v.min() - 1 and v.max() + 1 <= y1
    assert x0 >= u.min() - 2 and x1 <= u.max() + 2 and y0 >= v.min() - 2 and y1 <= v.max() + 2
    # clipped to the viewport, empty when every sphere is out of it; unknown when one reaches behind the eye
    wide = complex_camera._lit_box(eye, 640 / 480, 640, 480, centres + [[0.0, 0, 0], [1.0, 0, 0]], radii)
    assert wide[0] == complex_camera._lit_box(eye, 640 / 480, 640, 480, centres[:1], radii[:1])[0] and wide[2] == 640
    assert complex_camera._lit_box(eye, 640 / 480, 640, 480, centres + [30.0, 0, 0], radii)[::2] == (640, 640)
    assert complex_camera._lit_box(eye, 640 / 480, 640, 480, centres - [30.0, 0, 0], radii)[::2] == (0, 0)
    assert complex_camera._lit_box(eye, 640 / 480, 640, 480, np.array([[0.1, -0.19, 0.3]]), np.array([0.02])) is None
