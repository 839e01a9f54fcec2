import importlib.util
import pickle
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import psvs_sim  # noqa: F401  (registers the envs)
from psvs_sim.control.pbvs import AdaptiveGain
from psvs_sim.control.policy import IBVSPolicy, PBVSPolicy
from psvs_sim.errors import ControllerError, InvalidInputError
from psvs_sim.evaluation.controllers import Controller, GuardedController, parse_controller_spec


@pytest.fixture(scope="module")
def pose_env():
    env = gym.make("psvs_sim/Servo-v1", obs_mode="pose")
    yield env
    env.close()


@pytest.fixture(scope="module")
def features_env():
    env = gym.make("psvs_sim/Servo-v1", obs_mode="features")
    yield env
    env.close()


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    """A user's module of controllers on sys.path."""
    (tmp_path / "my_controllers.py").write_text(textwrap.dedent("""
        import numpy as np

        def forward(obs):
            return np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])

        class Stateful:
            obs_mode = "features"
            def __init__(self):
                self.resets = []
            def reset(self, info):
                self.resets.append(info)
            def act(self, obs):
                return np.zeros(6)

        class FromEnv:
            def __init__(self, scale):
                self.scale = scale
            @classmethod
            def for_env(cls, env):
                return cls(env.unwrapped.twist_scale)
            def __call__(self, obs):
                return np.zeros(6)

        instance = Stateful()
        not_a_controller = 42
        class BadMode:
            obs_mode = "pixels"
            def act(self, obs):
                return np.zeros(6)
    """))
    (tmp_path / "broken_controllers.py").write_text("raise RuntimeError('no licence server')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_builtin_specs_parse_with_typed_defaults_and_parameters():
    s = parse_controller_spec("pbvs")
    assert (s.kind, s.obs_mode, s.action_mode, dict(s.params)) == ("pbvs", "pose", "twist", {"gain": 1.0})
    assert dict(parse_controller_spec(" pbvs:gain=0.8 ").params) == {"gain": 0.8}
    a = parse_controller_spec("pbvs-adaptive:gain_at_0=3,slope_at_0=12")
    assert dict(a.params) == {"gain_at_0": 3.0, "gain_at_inf": 0.8, "slope_at_0": 12.0}
    i = parse_controller_spec("ibvs:interaction=mean,gain=0.5")
    assert (i.obs_mode, dict(i.params)) == ("features", {"gain": 0.5, "interaction": "mean"})
    assert pickle.loads(pickle.dumps(i)) == i  # a worker process rebuilds the controller from the spec


@pytest.mark.parametrize("spec, message", [
    ("pbvs:gian=0.8", r"controller 'pbvs': unknown parameter 'gian'; known: \['gain'\]"),
    ("pbvs:gain=fast", r"gain='fast' is not a number"),
    ("pbvs:gain=-1", r"gain=-1 must be > 0"),
    ("pbvs:gain=nan", r"gain=nan must be > 0 and finite"),
    ("pbvs:gain", r"'gain' is not key=value"),
    ("pbvs:gain=1,gain=2", r"'gain' given twice"),
    ("ibvs:interaction=middle", r"interaction='middle' must be one of \['current', 'desired', 'mean'\]"),
    ("pbvs-adaptive:gain_at_0=0.2", r"gain_at_0 \(0.2\) must exceed gain_at_inf \(0.8\)"),
    ("ppo", r"unknown controller spec 'ppo'"),
    ("", r"non-empty"),
    ("sb3:policy.pt", r"must be a saved .zip"),
    ("sb3:/nonexistent/policy.zip", r"no SB3 model file"),
])
def test_bad_specs_are_named_before_any_work(spec, message):
    with pytest.raises(InvalidInputError, match=message):
        parse_controller_spec(spec)


@pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is not None, reason="Stable-Baselines3 is installed")
def test_sb3_without_the_extra_names_the_install(tmp_path):
    model = tmp_path / "policy.zip"
    model.write_bytes(b"PK\x05\x06" + bytes(18))  # an empty zip: the file check passes first
    with pytest.raises(InvalidInputError, match=r'needs Stable-Baselines3, an optional extra: pip install -e "\.\[rl\]"'):
        parse_controller_spec(f"sb3:{model}:algo=SAC")
    with pytest.raises(InvalidInputError, match="algo='XYZ' must be one of"):
        parse_controller_spec(f"sb3:{model}:algo=XYZ")


def test_user_controllers_in_either_form(user_module, pose_env, features_env):
    f = parse_controller_spec("my_controllers:forward")
    assert (f.kind, f.obs_mode, f.action_mode) == ("module", "pose", "twist")
    c = f.build(pose_env)
    c.reset({})
    np.testing.assert_array_equal(c.act(np.zeros(20)), [0, 0, 0.5, 0, 0, 0])

    s = parse_controller_spec("my_controllers:Stateful")  # a class: one fresh instance per build
    assert s.obs_mode == "features"
    a, b = s.build(features_env), s.build(features_env)
    assert a.controller is not b.controller and isinstance(a.controller, Controller)
    a.reset({"seed": 1})
    assert a.controller.resets == [{"seed": 1}] and b.controller.resets == []

    e = parse_controller_spec("my_controllers:FromEnv").build(pose_env)
    np.testing.assert_array_equal(e.controller.scale, pose_env.unwrapped.twist_scale)
    assert parse_controller_spec("my_controllers:instance").build(features_env).controller.__class__.__name__ == "Stateful"


@pytest.mark.parametrize("spec, message", [
    ("no_such_module_xyz:act", r"module 'no_such_module_xyz' does not import: ModuleNotFoundError"),
    ("broken_controllers:act", r"does not import: RuntimeError: no licence server"),
    ("my_controllers:missing", r"has no attribute 'missing'"),
    ("my_controllers:not_a_controller", r"\(int\) is neither a callable"),
    ("my_controllers:BadMode", r"obs_mode='pixels'"),
])
def test_user_controller_errors_are_named(user_module, spec, message):
    with pytest.raises(InvalidInputError, match=message):
        parse_controller_spec(spec)


def test_a_controller_built_for_the_wrong_observation_is_refused(pose_env):
    with pytest.raises(InvalidInputError, match=r"controller 'ibvs' needs obs_mode='features', the env has 'pose'"):
        parse_controller_spec("ibvs").build(pose_env)


def test_the_guard_turns_every_failure_of_a_step_into_a_named_controller_error():
    def raises(obs):
        raise ZeroDivisionError("division by zero")

    cases = [
        (raises, "controller_raised", r"controller 'c' raised: ZeroDivisionError: division by zero"),
        (lambda obs: np.zeros(5), "controller_bad_shape", r"shape \(5,\), expected \(6,\)"),
        (lambda obs: None, "controller_bad_shape", r"shape \(\), expected"),
        (lambda obs: "left", "controller_bad_shape", r"returned a str"),
        (lambda obs: np.array([0, 0, np.nan, 0, 0, 0]), "controller_nonfinite", r"non-finite action"),
        (lambda obs: [0, 0, np.inf, 0, 0, 0], "controller_nonfinite", r"non-finite action"),
    ]
    for fn, reason, message in cases:
        with pytest.raises(ControllerError, match=message) as info:
            GuardedController(fn, "c").act(np.zeros(20))
        assert info.value.reason == reason

    class BadReset:
        def reset(self, info):
            raise KeyError("episode")

        def act(self, obs):
            return np.zeros(6)

    with pytest.raises(ControllerError, match="raised in reset: KeyError") as info:
        GuardedController(BadReset(), "r").reset({})
    assert info.value.reason == "controller_raised"

    def interrupted(obs):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # Ctrl-C stops the run, it is not the controller's failure
        GuardedController(interrupted, "k").act(np.zeros(20))
    with pytest.raises(InvalidInputError, match="neither a callable"):
        GuardedController(object(), "o")


def run_episode(env, controller, seed):
    obs, info = env.reset(seed=seed)
    controller.reset(info)
    for step in range(1, 501):
        obs, _, terminated, truncated, info = env.step(controller.act(obs))
        if terminated or truncated:
            break
    return info["is_success"], step


def test_builtin_controllers_match_their_policies_and_reach_the_goal(pose_env, features_env):
    # The specs build the baselines with the env's twist scale; on the same seeds both laws
    # reach Servo-v1's success (1 mm, 0.5 deg held 0.28 s) well inside the 500-step limit
    # (measured over seeds 0-19: PBVS median 173 steps, IBVS 174; adaptive PBVS over 0-29: 118).
    pbvs = parse_controller_spec("pbvs:gain=0.8").build(pose_env)
    ref = PBVSPolicy.for_env(pose_env, gain=0.8)
    obs, _ = pose_env.reset(seed=7)
    np.testing.assert_array_equal(pbvs.act(obs), ref(obs))
    adaptive = parse_controller_spec("pbvs-adaptive").build(pose_env)
    assert adaptive.controller.gain == AdaptiveGain(2.5, 0.8, 10.0)
    ibvs = parse_controller_spec("ibvs").build(features_env)
    assert isinstance(ibvs.controller, IBVSPolicy) and ibvs.controller.interaction == "current"
    for seed in range(3):
        for env, c in ((pose_env, parse_controller_spec("pbvs").build(pose_env)), (pose_env, adaptive),
                       (features_env, ibvs)):
            success, steps = run_episode(env, c, seed)
            assert success and steps < 300, (c.name, seed, steps)


@pytest.mark.slow
@pytest.mark.parametrize("spec", ["pbvs", "pbvs-adaptive", "ibvs", "ibvs:interaction=mean", "ibvs:interaction=desired"])
def test_every_builtin_controller_reaches_the_goal_from_30_random_starts(spec):
    # Measured (scripts/compare_controllers.py --seeds 30): 30/30 for each, slowest 197-221 steps.
    s = parse_controller_spec(spec)
    env = gym.make("psvs_sim/Servo-v1", obs_mode=s.obs_mode)
    controller = s.build(env)
    results = [run_episode(env, controller, seed) for seed in range(30)]
    env.close()
    assert all(ok for ok, _ in results) and max(steps for _, steps in results) < 300, results
