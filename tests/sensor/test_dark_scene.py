"""At the LED exposure the renderer leaves out the floor, the sky and other dark geoms only
where that changes no pixel: every culled render equals MuJoCo's own full render (its geom
order, the sky always drawn, nothing left out), and an LED that the floor or the table
hides stays hidden."""

import contextlib

import mujoco
import numpy as np
import pytest

from psvs_sim.geometry import make_pose
from psvs_sim.sensor import complex_camera, dark_scene, scene_geoms
from psvs_sim.sensor.complex_camera import ComplexCamera
from psvs_sim.sensor.effects import SensorEffects
from psvs_sim.sensor.exposure import led_exposure_model
from psvs_sim.sim.servo import paradigm1_setup

from test_complex_camera import _look_down, floor_bench_scene


@contextlib.contextmanager
def _mujoco_full_render(monkeypatch):
    """The truth: MuJoCo's scene as mjv_updateScene builds it, the sky always drawn."""
    with monkeypatch.context() as m:
        m.setattr(dark_scene.DarkSceneCuller, "classify", lambda self, scn, geoms: None)
        m.setattr(complex_camera, "_draw_planes_late", lambda geoms, ngeom: None)
        m.setattr(complex_camera, "_sky_hidden", lambda *args: False)
        yield


def _views(cam, data):
    frame = cam.render(data, views=True)
    names = [mujoco.mj_id2name(cam.model, mujoco.mjtObj.mjOBJ_GEOM, g.objid) for g in cam._geoms[:cam._scene.ngeom]]
    return frame.left, frame.right, names, bool(cam._scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX])


def _truth(cam, data, monkeypatch):
    with _mujoco_full_render(monkeypatch):
        left, right, names, sky = _views(cam, data)
    assert sky and "floor" in names
    return left, right


@pytest.fixture(scope="module")
def robot_world():
    setup = paradigm1_setup("fast", noise=False)
    cam = ComplexCamera(led_exposure_model(setup.world.model), setup.world.config, effects=SensorEffects.noiseless())
    yield setup, cam
    cam.close()


def test_servo_views_lose_floor_table_and_sky_and_keep_every_pixel(robot_world, monkeypatch):
    setup, cam = robot_world
    world = setup.world
    rng = np.random.default_rng(3)
    world.set_tob_pose(setup.T_world_tob)
    joints = [setup.q0] + [setup.q0 + rng.uniform(-0.06, 0.06, setup.q0.shape) for _ in range(7)]
    for q in joints:
        world.set_joint_state(q)
        left, right, names, sky = _views(cam, world.data)
        truth = _truth(cam, world.data, monkeypatch)
        assert np.array_equal(left, truth[0]) and np.array_equal(right, truth[1])
        # the rule fired: only the TOB is drawn, no sky
        assert names == ["tob_plate", "tob_led0", "tob_led1", "tob_led2"] and not sky
        assert left.max() > 100 and right.max() > 100  # the LEDs' glows are in both views


def test_colour_views_read_where_the_leds_are_keep_every_pixel(robot_world, monkeypatch):
    setup, _ = robot_world
    world = setup.world
    world.set_tob_pose(setup.T_world_tob)
    world.set_joint_state(setup.q0)
    with ComplexCamera(led_exposure_model(world.model), world.config, effects=SensorEffects.noiseless(), rgb=True) as cam:
        left, right, names, _ = _views(cam, world.data)
        truth = _truth(cam, world.data, monkeypatch)
    assert left.shape == (480, 640, 3) and names == ["tob_plate", "tob_led0", "tob_led1", "tob_led2"]
    assert np.array_equal(left, truth[0]) and np.array_equal(right, truth[1]) and left.max() > 100


def test_saturating_leds_are_lifted_in_the_lit_boxes_as_over_the_whole_view(robot_world, monkeypatch):
    """The clipped-radiance lift of the blend is applied inside the read-back boxes only:
    the same noisy image as with the whole views read and lifted."""
    setup, _ = robot_world
    world = setup.world
    world.set_tob_pose(setup.T_world_tob)
    world.set_joint_state(setup.q0)
    model = led_exposure_model(world.model)
    mat = model.material("tob_led_mat").id
    model.mat_emission[mat], model.mat_rgba[mat, 3] = 10 * model.mat_emission[mat], 1.0  # glowing squares that clip
    images = []
    for boxed in (True, False):
        with monkeypatch.context() as m, ComplexCamera(model, world.config, rng=np.random.default_rng(5)) as cam:
            if not boxed:
                m.setattr(complex_camera, "_lit_box", lambda *args: None)
            frame = cam.render(world.data, views=True)
            assert (cam._lit is not None) == boxed
        images.append(frame.image)
    assert np.count_nonzero(frame.left == 255) > 20 and np.count_nonzero(images[0] == 255) > 20
    assert np.array_equal(images[0], images[1])


def _along_sight(cam, data, T_world_tob, z):
    """The TOB moved along the line of sight from the left eye through it, to height ``z``."""
    eye = data.cam_xpos[cam._cam_ids["left"]]
    p = T_world_tob[:3, 3]
    return make_pose(T_world_tob[:3, :3], eye + (z - eye[2]) / (p[2] - eye[2]) * (p - eye))


@pytest.mark.parametrize("z, occluder", [(-0.75, "table_top"), (-1.1, "floor")])
def test_an_led_under_the_table_or_the_floor_stays_hidden(robot_world, monkeypatch, z, occluder):
    setup, cam = robot_world
    world = setup.world
    world.set_joint_state(setup.q0)
    world.set_tob_pose(_along_sight(cam, world.data, setup.T_world_tob, z))
    mujoco.mj_forward(world.model, world.data)
    try:
        left, right, names, _ = _views(cam, world.data)
        truth = _truth(cam, world.data, monkeypatch)
        # the occluder must stay, and does its job: the views are black ...
        assert occluder in names and "table_top" in names
        assert np.array_equal(left, truth[0]) and np.array_equal(right, truth[1]) and left.max() == 0
        # ... where leaving it out would show the LEDs (the rule had something to get wrong)
        with monkeypatch.context() as m:
            m.setattr(dark_scene, "_plane_may_hide", lambda g, *args: False)
            m.setattr(dark_scene, "solids_may_hide", lambda pos, *args: np.zeros(len(pos), bool))
            leaky = cam.render(world.data, views=True)
        assert leaky.left.max() > 100
    finally:
        world.set_tob_pose(setup.T_world_tob)


@pytest.fixture(scope="module")
def dim_floor_bench(config):
    bench = floor_bench_scene(config)
    cam = ComplexCamera(led_exposure_model(bench.model), config, effects=SensorEffects.noiseless(), rgb=True)
    yield bench, cam
    cam.close()


def test_the_dark_sky_and_its_haze_are_skipped_at_any_tilt(dim_floor_bench, config, monkeypatch):
    bench, cam = dim_floor_bench
    for deg in (-40, -10, 0, 9, 21, 80):  # looking up at the sky, along the horizon, down at the floor
        _look_down(bench, config, deg)
        left, right, names, sky = _views(cam, bench.data)
        truth = _truth(cam, bench.data, monkeypatch)
        assert np.array_equal(left, truth[0]) and np.array_equal(right, truth[1]), deg
        assert not sky, deg
        if deg == 0:  # the TOB in view and the floor's far side under the horizon haze
            assert left.max() > 100 and "floor" not in names


def test_an_led_under_the_bench_floor_keeps_the_floor(dim_floor_bench, config, monkeypatch):
    # Looking 45 deg down, the optical axis meets the floor (y = 0.25 m) 0.354 m away. The
    # TOB faces the camera on the axis: at 0.3 m all its LEDs hover above the floor, at
    # 0.36 m the LEDs at TOB y >= 0 are under it (one stays above), at 0.6 m all are.
    bench, cam = dim_floor_bench
    _look_down(bench, config, 45)
    try:
        for d, under in ((0.3, 0), (0.36, 2), (0.6, 3)):
            bench.place("tob", make_pose(t=[0.0, 0.0, d]))
            ids = [mujoco.mj_name2id(bench.model, mujoco.mjtObj.mjOBJ_GEOM, f"tob_led{i}") for i in range(3)]
            assert sum(bench.data.geom_xpos[i][1] > 0.25 for i in ids) == under
            left, right, names, _ = _views(cam, bench.data)
            truth = _truth(cam, bench.data, monkeypatch)
            assert np.array_equal(left, truth[0]) and np.array_equal(right, truth[1]), d
            assert ("floor" in names) == (under > 0), d
            assert (left.max() == 0) == (under == 3), d
    finally:
        bench.park("tob")


def test_lit_renders_leave_nothing_out(config):
    bench = floor_bench_scene(config)
    with ComplexCamera(bench.model, config, effects=SensorEffects.noiseless()) as cam:
        _look_down(bench, config, 80)
        cam.render(bench.data)
        assert cam._culler.classify(cam._scene, cam._geoms) is None  # the lit floor is bright
        scn = mujoco.MjvScene(bench.model, maxgeom=1000)
        option = mujoco.MjvOption()
        for g in complex_camera.HIDDEN_GROUPS:
            option.geomgroup[g] = 0
        mujoco.mjv_updateScene(bench.model, bench.data, option, None, mujoco.MjvCamera(), mujoco.mjtCatBit.mjCAT_ALL, scn)
        assert cam._scene.ngeom == scn.ngeom


def _scene_with_lights(*lights):
    scn = mujoco.MjvScene(mujoco.MjModel.from_xml_string("<mujoco/>"), maxgeom=10)
    scn.nlight = len(lights)
    for slot, (kind, ambient, diffuse, specular, attenuation) in zip(scn.lights, lights):
        slot.type, slot.ambient, slot.diffuse, slot.specular, slot.attenuation = kind, ambient, diffuse, specular, attenuation
    return scn


def test_light_sums_follow_the_fixed_function_lighting():
    D, S, P = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, mujoco.mjtLightType.mjLIGHT_SPOT, mujoco.mjtLightType.mjLIGHT_POINT
    assert dark_scene.light_sums(_scene_with_lights()) == (0.3, 0.0)  # MuJoCo's ambient without lights
    # directional: factor 1; spot with attenuation 1/(0.5 + ...) <= 2; channels: the largest sum
    ad, spec = dark_scene.light_sums(_scene_with_lights((D, [0.1, 0, 0], [0.2, 0.5, 0], [0.3, 0, 0], [1, 0, 0]),
                                                        (S, [0, 0, 0], [0, 0, 0.1], [0, 0.05, 0], [0.5, 0.1, 0.2])))
    assert ad == pytest.approx(0.5 + 2 * 0.1) and spec == pytest.approx(0.3 + 2 * 0.05)
    assert dark_scene.light_sums(_scene_with_lights((S, [0, 0, 0], [0.1, 0.1, 0.1], [0, 0, 0], [0, 1, 0]))) is None
    assert dark_scene.light_sums(_scene_with_lights((P, [0, 0, 0], [0.1, 0.1, 0.1], [0, 0, 0], [1, 0, 0]))) is None


def _box(pos, half):
    g = mujoco.MjvGeom()
    g.type, g.objtype = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtObj.mjOBJ_GEOM
    g.pos, g.size, g.mat = pos, half, np.eye(3)
    g.modelrbound = float(np.linalg.norm(half))
    return g


def _may_hide(geoms, eyes, centres, radii):
    """The kernel on scene geoms, as DarkSceneCuller.drop calls it."""
    return dark_scene.solids_may_hide(np.array([g.pos for g in geoms], float), *scene_geoms.geom_supports(geoms),
                                      np.asarray(eyes, float), np.asarray(centres, float), np.asarray(radii, float))


def test_a_box_hides_a_bright_sphere_only_when_it_meets_a_sightline():
    eyes = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0]])
    centre, radius = np.array([[0.0, 0.0, 0.0]]), np.array([0.01])
    # a wide slab 2 cm under the sphere: its bounding sphere swallows everything, its top face separates;
    # raised to touch the sphere's bottom within the margin, or put between eye and sphere: it may hide;
    # a small cube beside the sightlines, 5 cm clear of both: apart along the gap direction
    boxes = [_box([0.0, 0.0, -0.03], [1.0, 1.0, 0.01]), _box([0.0, 0.0, -0.02005], [1.0, 1.0, 0.01]),
             _box([0.05, 0.0, 0.5], [1.0, 1.0, 0.01]), _box([0.2, 0.0, 0.5], [0.02, 0.02, 0.02])]
    assert _may_hide(boxes, eyes, centre, radius).tolist() == [False, True, True, False]
    # a dark ball beside the left eye's sightline (the segment down the z axis): within the
    # 0.1 mm margin of touching its hull counts as touching, twice the margin is clear
    margin = dark_scene._MARGIN_M
    balls = []
    for clearance in (0.5 * margin, 2 * margin):
        g = _box([-(0.01 + 0.05 + clearance), 0.0, 0.5], [0.05, 0.05, 0.05])
        g.type, g.modelrbound = mujoco.mjtGeom.mjGEOM_SPHERE, 0.05
        balls.append(g)
    assert _may_hide(balls, eyes, centre, radius).tolist() == [True, False]
    # with nothing bright there is nothing to hide
    assert not _may_hide(boxes, eyes, np.zeros((0, 3)), np.zeros(0)).any()


# The NumPy statement of solids_may_hide (the kernel), and of the supports it uses.
def _half_extents(kind, size, bound, axes, directions):
    along = np.abs(directions @ axes)
    if kind == scene_geoms.SUPPORT_BOX:
        return along @ size
    if kind == scene_geoms.SUPPORT_ELLIPSOID:
        return np.linalg.norm(size * along, axis=-1)
    if kind == scene_geoms.SUPPORT_CAPSULE:
        return size[0] + size[2] * along[..., 2]
    if kind == scene_geoms.SUPPORT_CYLINDER:
        return size[0] * np.sqrt(np.maximum(0.0, 1.0 - along[..., 2] ** 2)) + size[2] * along[..., 2]
    return np.full(along.shape[:-1], bound)


def _solids_may_hide(pos, kinds, sizes, bounds, axes, eyes, centres, radii):
    margin = dark_scene._MARGIN_M
    starts, ends = np.repeat(eyes, len(centres), axis=0), np.tile(centres, (len(eyes), 1))
    r, seg = np.tile(radii, len(eyes)), ends - starts
    rel = pos[:, None, :] - starts
    s = np.clip(np.einsum("npj,pj->np", rel, seg) / np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300), 0.0, 1.0)
    gaps = rel - s[..., None] * seg
    meets = ~np.all(np.linalg.norm(gaps, axis=2) - bounds[:, None] > r + margin, axis=1)
    out = []
    for k in range(len(pos)):
        dist = np.linalg.norm(gaps[k], axis=1)
        if not meets[k] or kinds[k] == scene_geoms.SUPPORT_NONE or not np.all(dist > 0):
            out.append(bool(meets[k]))
            continue
        open_ = dist - _half_extents(kinds[k], sizes[k], bounds[k], axes[k], gaps[k] / dist[:, None]) <= r + margin
        for axis in axes[k].T:
            c, e = pos[k] @ axis, _half_extents(kinds[k], sizes[k], bounds[k], axes[k], axis)
            a, b = starts @ axis, ends @ axis
            open_ &= (c + e + margin >= np.minimum(a, b - r)) & (c - e - margin <= np.maximum(a, b + r))
        out.append(bool(open_.any()))
    return np.array(out)


def _random_rotation(rng):
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_the_kernel_decides_as_its_numpy_statement_on_random_scenes():
    rng = np.random.default_rng(7)
    kinds = [scene_geoms.SUPPORT_BOX, scene_geoms.SUPPORT_ELLIPSOID, scene_geoms.SUPPORT_CAPSULE,
             scene_geoms.SUPPORT_CYLINDER, scene_geoms.SUPPORT_SPHERE_BOUND, scene_geoms.SUPPORT_NONE]
    decided = []
    for _ in range(300):
        n, m = 6, int(rng.integers(1, 4))
        eyes, centres = rng.uniform(-0.2, 0.2, (2, 3)) + [0, 0, 1.0], rng.uniform(-0.3, 0.3, (m, 3))
        radii = rng.uniform(0.005, 0.05, m)
        pos, sizes = rng.uniform(-0.6, 0.8, (n, 3)), rng.uniform(0.01, 0.4, (n, 3))
        axes = np.array([_random_rotation(rng) for _ in range(n)])
        kind = np.array([kinds[i % len(kinds)] for i in range(n)], np.int64)
        bounds = np.linalg.norm(sizes, axis=1) + 0.3 * (kind == scene_geoms.SUPPORT_CAPSULE)
        got = dark_scene.solids_may_hide(pos, kind, sizes, bounds, axes, eyes, centres, radii)
        assert got.tolist() == _solids_may_hide(pos, kind, sizes, bounds, axes, eyes, centres, radii).tolist()
        decided.append(got)
    decided = np.concatenate(decided)
    assert 0.2 < decided.mean() < 0.8  # both answers, often


@pytest.mark.parametrize("kind", ["box", "ellipsoid", "capsule", "cylinder"])
def test_half_extents_are_the_supports_of_the_drawn_solids(kind):
    """Against the largest projection of points sampled on each solid's surface (the
    boxes' corners exactly; curved surfaces within the sampling's spacing)."""
    rng = np.random.default_rng(3)
    size, axes = np.array([0.3, 0.2, 0.1]), _random_rotation(rng)
    t, z = np.meshgrid(np.linspace(0, 2 * np.pi, 721), np.linspace(-1, 1, 401))
    if kind == "box":
        local = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * size
    elif kind == "ellipsoid":
        ring = np.sqrt(1 - z ** 2)
        local = np.stack([ring * np.cos(t), ring * np.sin(t), z], -1).reshape(-1, 3) * size
    else:  # radius size[0], half-length size[2] along the local z axis
        rim = np.stack([size[0] * np.cos(t), size[0] * np.sin(t), np.sign(z) * size[2]], -1).reshape(-1, 3)
        if kind == "capsule":  # the caps' spheres
            cap = np.stack([np.sqrt(1 - z ** 2) * np.cos(t), np.sqrt(1 - z ** 2) * np.sin(t), z], -1).reshape(-1, 3)
            rim = np.concatenate([cap * size[0] + [0, 0, size[2]], cap * size[0] - [0, 0, size[2]]])
        local = rim
    code = {"box": scene_geoms.SUPPORT_BOX, "ellipsoid": scene_geoms.SUPPORT_ELLIPSOID,
            "capsule": scene_geoms.SUPPORT_CAPSULE, "cylinder": scene_geoms.SUPPORT_CYLINDER}[kind]
    points = local @ axes.T
    for d in rng.normal(size=(20, 3)):
        d /= np.linalg.norm(d)
        got = scene_geoms.half_extent_along(code, size, 0.0, axes, d)
        assert got == pytest.approx((points @ d).max(), abs=1e-9 if kind == "box" else 3e-5)
        assert got == pytest.approx(_half_extents(code, size, 0.0, axes, d), abs=1e-15)


def test_texel_peaks_are_the_largest_colour_texel():
    spec = mujoco.MjSpec()
    for name, rgb in (("a", [0.2, 0.6, 0.4]), ("b", [0.0, 0.0, 0.0])):
        t = spec.add_texture()
        t.name, t.type, t.builtin, t.rgb1, t.width, t.height = name, mujoco.mjtTexture.mjTEXTURE_2D, mujoco.mjtBuiltin.mjBUILTIN_FLAT, rgb, 4, 4
    np.testing.assert_allclose(dark_scene.texel_peaks(spec.compile()), [round(0.6 * 255) / 255, 0.0], atol=1 / 255)


def test_a_dark_sky_is_drawn_while_a_bright_geom_lies_beyond_it(dim_floor_bench, config):
    # mjr_render's skybox: a polygonal cylinder of radius 0.7 x far around the mean eye; it
    # writes depth before the transparent LEDs are drawn, so an LED beyond it is hidden.
    bench, cam = dim_floor_bench
    _look_down(bench, config, 0)
    cam.render(bench.data)
    scn = cam._scene
    head = 0.5 * (np.asarray(scn.camera[0].pos) + np.asarray(scn.camera[1].pos))
    far = 0.5 * (scn.camera[0].frustum_far + scn.camera[1].frustum_far)
    direction = np.array([0.0, -0.6, 0.8])
    for distance, inside in ((0.5 * far, True), (0.65 * far, True), (0.7 * far, False), (2 * far, False)):
        assert cam._culler.bright_inside_sky(scn, (head + distance * direction)[None], np.array([0.01])) == inside


@pytest.mark.slow
def test_every_frame_of_a_rendered_servo_run_equals_the_full_render(monkeypatch):
    from psvs_sim.sim.servo import run_servo

    setup = paradigm1_setup("image", noise=True)
    cam = setup.sensor.camera(setup.world)
    fast = cam.render_views
    compared, culled = [], []

    def checked(data):
        with _mujoco_full_render(monkeypatch):
            truth = [v.copy() for v in fast(data)]
        views = fast(data)
        compared.append(all(np.array_equal(v, t) for v, t in zip(views, truth)))
        culled.append(cam._scene.ngeom)
        return views

    monkeypatch.setattr(cam, "render_views", checked)
    try:
        summary = run_servo(setup, duration_s=8.0, progress=False, images=False).summary
    finally:
        setup.close()
    assert len(compared) > 250 and all(compared)
    assert max(culled) == 4  # the floor and the table left out of every frame
    assert summary["lost_cycles"] == 0
