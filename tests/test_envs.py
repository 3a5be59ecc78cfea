"""The Gymnasium environments: the standard checkers, spaces, info, options, determinism, bad
input, termination and truncation, and the passive compass walk at the published period."""

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import stepladder_env
from stepladder_env import _core
from stepladder_env.envs import _COMMON_DOC, OBSERVATION, StepladderEnv

IDS = stepladder_env.ENV_IDS

#: Gymnasium's checker warns about any infinite Box bound; the angles and rates of the walker
#: have no bound (a failure ends the episode instead), so ±inf is the honest space.
INFINITE_BOUND_WARNINGS = r".*A Box observation space (minimum|maximum) value is -?infinity"


def rollout(env, seed, steps, action_seed=1):
    """Observations, rewards, flags and info scalars of `steps` random steps, with resets."""
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    record = [obs]
    for _ in range(steps):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        record += [obs, reward, terminated, truncated, info["q"], info["t"], info["failure"]]
        if terminated or truncated:
            obs, _ = env.reset()
            record.append(obs)
    return record


def assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y


def test_ids_are_registered_with_step_limits():
    for env_id in IDS:
        spec = gym.spec(env_id)
        # 20 s of control steps; the stepper decides once per cycle: 20 cycles (about 50 s)
        assert spec.max_episode_steps == (20 if env_id == stepladder_env.STEPPER_ID else 400)
        assert spec.vector_entry_point is not None


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=INFINITE_BOUND_WARNINGS)
        check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_spaces_dtypes_and_info(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32
    assert obs.shape == (14,)
    assert obs in env.observation_space
    assert info["q"].shape == (5,)
    assert info["qd"].shape == (5,)
    assert info["mode"] in ("A", "B", "DS")
    assert info["t"] == 0.0
    act_dim = {"StepladderDecorator": 1, "StepladderStepper": 6}.get(env_id.split("-")[0], 2)
    assert env.action_space == gym.spaces.Box(-1, 1, (act_dim,), np.float32)

    obs, reward, terminated, truncated, info = env.step(np.zeros(act_dim, np.float32))
    assert obs.dtype == np.float32
    assert type(reward) is float
    assert type(terminated) is bool
    assert type(truncated) is bool
    for key in (
        "reward_progress",
        "reward_energy",
        "reward_fall",
        "reward_alive",
        "progress",
        "energy_step",
        "x_position",
        "distance",
        "energy",
        "cost_of_transport",
        "t",
    ):
        assert type(info[key]) is float, key
    assert info["reward_progress"] + info["reward_energy"] + info["reward_fall"] + info[
        "reward_alive"
    ] == pytest.approx(reward, abs=1e-12)
    assert info["mode"] in _core.SUPPORT_NAMES.values()
    assert all(f in ("off", "stick", "slide+", "slide-") for f in info["feet"])
    assert info["failure"] == ""
    assert isinstance(info["events"], list)
    assert info["q"].shape == (5,)
    assert info["qd"].shape == (5,)
    if env_id == stepladder_env.STEPPER_ID:  # one cycle: many control periods
        assert info["t"] > 1.0 and len(info["events"]) >= 2
    else:
        assert info["t"] == pytest.approx(env.unwrapped.config["control_dt"])
    env.close()


def test_observation_table_matches_the_core():
    assert [row[0] for row in OBSERVATION] == list(_core.OBS_NAMES)
    for cls in (
        stepladder_env.envs.StepladderImpulseEnv,
        stepladder_env.envs.CompassGaitEnv,
        stepladder_env.envs.StepladderDecoratorEnv,
    ):
        rows = re.findall(r"^\s*\| (\d+) \| (\w+) \|", cls.__doc__, flags=re.M)
        assert [name for _, name in rows] == list(_core.OBS_NAMES), cls.__name__
    for heading in (
        "Description",
        "Action Space",
        "Observation Space",
        "Rewards",
        "Starting State",
        "Episode End",
        "Arguments",
        "Version History",
        "References",
    ):
        for cls in (
            stepladder_env.envs.StepladderImpulseEnv,
            stepladder_env.envs.StepladderDecoratorEnv,
            stepladder_env.envs.CompassGaitEnv,
        ):
            assert f"## {heading}" in cls.__doc__, (cls.__name__, heading)


def test_documented_defaults_match_the_core():
    defaults = _core.TaskBatch.default_config()
    rows = re.findall(r"^\s*\| `(\w+)` \| ([^|]+) \|", _COMMON_DOC, flags=re.M)
    checked = 0
    for key, value in rows:
        value = value.strip()
        if key not in defaults or value == "see above" or isinstance(defaults[key], dict):
            continue
        want = defaults[key]
        got = value.strip('"') if isinstance(want, str) else float(value)
        assert got == want, key
        checked += 1
    assert checked >= 15


def test_options_reach_the_task():
    env = gym.make(
        "StepladderImpulse-v0",
        control_dt=0.02,
        impulse_max=1.5,
        params={"slope": 0.05, "mu": 0.9},
        contact="stick",
        friction="fail",
        w_alive=0.5,
        w_energy=2.0,
        reset_noise=0.0,
        num_threads=1,
    )
    config = env.unwrapped.config
    assert config["control_dt"] == 0.02
    assert config["impulse_max"] == 1.5
    assert config["params"]["slope"] == 0.05
    assert config["params"]["mu"] == 0.9
    assert config["params"]["m_torso"] == 0.0  # the 4-DOF model
    assert (config["contact"], config["friction"]) == ("stick", "fail")
    assert (config["w_alive"], config["w_energy"]) == (0.5, 2.0)
    assert env.metadata["render_fps"] == pytest.approx(50.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert info["t"] == pytest.approx(0.02)
    assert info["reward_alive"] == 0.5


def test_params_overrides_merge_with_the_id_preset():
    config = gym.make("CompassGait-v0", params={"slope": 0.06}).unwrapped.config
    goswami = _core.Params.preset("goswami").to_dict()
    assert config["params"] == {**goswami, "slope": 0.06}
    assert config["gait"] == "compass"
    decorator = gym.make("StepladderDecorator-v0").unwrapped.config
    assert decorator["params"] == _core.Params.preset("stepladder").to_dict()


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout(env_id):
    a = rollout(gym.make(env_id, max_episode_steps=15), seed=11, steps=40)
    b = rollout(gym.make(env_id, max_episode_steps=15), seed=11, steps=40)
    assert_same(a, b)
    c = rollout(gym.make(env_id, max_episode_steps=15), seed=12, steps=40)
    assert not np.array_equal(a[0], c[0])


def test_unseeded_resets_differ_and_continue_the_stream():
    env = gym.make("StepladderImpulse-v0")
    first, _ = env.reset(seed=5)
    second, _ = env.reset()
    assert not np.array_equal(first, second)
    again, _ = env.reset(seed=5)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(env.reset()[0], second)


def test_actions_outside_the_box_are_clipped():
    results = []
    for action in ([1.0, -1.0], [7.0, -30.0]):
        env = gym.make("CompassGait-v0")
        env.reset(seed=0)
        results.append(env.step(np.array(action, np.float32)))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    assert results[0][1] == results[1][1]


def test_failure_terminates_with_its_reason():
    env = gym.make("StepladderImpulse-v0", w_fall=2.5)
    env.reset(seed=0)
    # A full upward hip impulse throws the 6.5 kg ladder off the ground.
    _, reward, terminated, truncated, info = env.step(np.array([0.0, 1.0], np.float32))
    assert terminated and not truncated
    assert info["failure"] == "flight"
    assert reward == pytest.approx(info["reward_progress"] + info["reward_energy"] - 2.5)
    assert info["failure"] in _core.FAILURE_NAMES.values()
    assert info["reward_fall"] == -2.5
    assert info["events"][-1]["type"] == "flight"


def test_truncation_by_the_registered_time_limit():
    env = gym.make("CompassGait-v0", max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2, np.float32))[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]


def test_passive_compass_walk_at_the_published_period():
    """Goswami et al.: the passive gait's step period is 0.7343 s at g = 9.81 (MODEL.md §6)."""
    env = gym.make("CompassGait-v0", reset_noise=0.0)
    env.reset(seed=0)
    touchdowns = []
    for _ in range(150):  # 7.5 s, about 10 steps
        _, _, terminated, _, info = env.step(np.zeros(2, np.float32))
        assert not terminated, info["failure"]
        touchdowns += [e for e in info["events"] if e["type"] == "touchdown"]
    assert len(touchdowns) >= 9
    periods = np.diff([e["t"] for e in touchdowns])
    np.testing.assert_allclose(periods, 0.7343, atol=1e-3)
    feet = [e["foot"] for e in touchdowns]
    assert feet[:4] == ["B", "A", "B", "A"]  # the legs alternate
    assert info["distance"] > 3.0
    assert info["energy"] == 0.0  # passive: no input energy


@pytest.mark.parametrize(
    ("options", "error", "name"),
    [
        ({"control_dt": -1.0}, ValueError, "control_dt"),
        ({"control_dt": float("nan")}, ValueError, "control_dt"),
        ({"bogus_option": 1}, ValueError, "bogus_option"),
        ({"params": {"m_leg": -1.0}}, ValueError, "m_leg"),
        ({"params": {"leg_mass": 1.0}}, ValueError, "leg_mass"),
        ({"params": 3.0}, TypeError, "params"),
        ({"gait": "hop"}, ValueError, "gait"),
        ({"contact": "glue"}, ValueError, "contact"),
        ({"preset": "ostrich"}, ValueError, "preset"),
        ({"w_energy": "a lot"}, TypeError, "w_energy"),
        ({"num_threads": 0}, ValueError, "num_threads"),
    ],
)
def test_bad_options_name_the_argument(options, error, name):
    with pytest.raises(error, match=name):
        gym.make("StepladderImpulse-v0", **options)


@pytest.mark.parametrize(
    ("action", "error", "name"),
    [
        (np.zeros(3), ValueError, "action"),
        (np.zeros((1, 2)), ValueError, "action"),
        (np.array([np.nan, 0.0]), ValueError, "finite"),
        (np.array(["a", "b"]), TypeError, "action"),
    ],
)
def test_bad_actions_name_the_argument(action, error, name):
    env = gym.make("CompassGait-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(error, match=name):
        env.step(action)


def test_unknown_render_mode_names_the_argument():
    # (gymnasium.make would warn first; the class itself refuses it.)
    with pytest.raises(ValueError, match="render_mode"):
        stepladder_env.envs.StepladderImpulseEnv(render_mode="ascii")


def test_base_class_is_the_impulse_task():
    env = StepladderEnv()
    assert env.config["actuation"] == "impulse"
    assert env.obs_names == list(_core.OBS_NAMES)


#: An open-loop decorator motion for the residual action (two harmonics, ramped in over 1 s).
FEEDFORWARD = {"offset": 0.2, "amp": [0.3, 0.1], "omega": [4.5, 9.0], "phase": [0.0, 1.0], "ramp": 1.0}


def test_decorator_v1_mounts_the_drive_on_leg_b():
    v0 = gym.make("StepladderDecorator-v0", reset_noise=0.0)
    v1 = gym.make("StepladderDecorator-v1", reset_noise=0.0)
    assert v0.unwrapped.config["decorator_mount"] == "hip"
    assert v1.unwrapped.config["decorator_mount"] == "leg_b"
    o0, _ = v0.reset(seed=0)
    o1, _ = v1.reset(seed=0)
    np.testing.assert_array_equal(o0, o1)
    for _ in range(4):
        o0, *_ = v0.step(np.array([0.8], np.float32))
        o1, *_ = v1.step(np.array([0.8], np.float32))
    # The same commands, other physics: the drive's reaction turns leg B.
    assert abs(o0[1] - o1[1]) > 1e-3


def test_decorator_v2_is_v1_integrated_by_dop853():
    """The same episodes to the integrators' error (DOPRI5 and DOP853 at rtol 1e-8 on v1's
    physics): the contact-switched stepper walking 8 s, its liftoffs and touchdowns and all."""
    from training.policies import DecoratorStepper

    opts = dict(control_dt=0.02, theta3_max=1.5, stance_half_angle=0.35, reset_noise=0.0,
                max_episode_steps=1000)
    v1 = gym.make("StepladderDecorator-v1", **opts)
    v2 = gym.make("StepladderDecorator-v2", **opts)
    c1, c2 = v1.unwrapped.config, v2.unwrapped.config
    assert (c1["integrator"], c2["integrator"]) == ("dopri5", "dop853")
    assert {k: v for k, v in c2.items() if k != "integrator"} == {
        k: v for k, v in c1.items() if k != "integrator"}
    policy = DecoratorStepper(control_dt=0.02, theta3_max=1.5)
    o1, _ = v1.reset(seed=0)
    o2, _ = v2.reset(seed=0)
    np.testing.assert_array_equal(o1, o2)
    kinds = []
    for k in range(400):
        a = policy(o1[None, :], k)[0].astype(np.float32)
        o1, r1, t1, _, i1 = v1.step(a)
        o2, r2, t2, _, i2 = v2.step(a)
        assert not t1 and not t2, k
        np.testing.assert_allclose(o2, o1, atol=1e-5)
        assert r2 == pytest.approx(r1, rel=1e-4, abs=1e-7)
        kinds += [e["type"] for e in i1["events"]]
        assert [e["type"] for e in i2["events"]] == [e["type"] for e in i1["events"]], k
    assert kinds.count("touchdown") >= 4 and kinds.count("liftoff") >= 4
    assert i2["energy"] == pytest.approx(i1["energy"], rel=1e-5)
    assert i2["distance"] == pytest.approx(i1["distance"], abs=1e-5)


def test_residual_decorator_action_observes_the_gait_phase():
    env = gym.make("StepladderDecorator-v1", decorator_action="residual", feedforward=FEEDFORWARD,
                   theta3_max=0.2, reset_noise=0.0)
    assert env.observation_space.shape == (16,)
    obs, info = env.reset(seed=0)
    assert obs.shape == (16,)
    assert obs[14:].tolist() == [0.0, 1.0]  # sin, cos of ω_1 t at t = 0
    assert info["q"][4] == pytest.approx(0.2)  # at rest at the gait's offset (it ramps in)
    # A zero residual follows the feed-forward motion exactly enough to see it.
    for _ in range(30):
        obs, _, terminated, _, info = env.step(np.zeros(1, np.float32))
        if terminated:
            break
    t = info["t"]
    assert obs[14] == pytest.approx(np.sin(4.5 * t), abs=1e-6)
    ff = FEEDFORWARD
    harmonics = zip(ff["amp"], ff["omega"], ff["phase"])
    theta_ff = ff["offset"] + sum(a * np.sin(w * t + p) for a, w, p in harmonics)
    assert info["q"][4] == pytest.approx(theta_ff, abs=1e-3)
    with pytest.raises(ValueError, match="feedforward"):
        gym.make("StepladderDecorator-v1", decorator_action="residual")
    with pytest.raises(ValueError, match="feedforward"):
        gym.make("StepladderDecorator-v1", decorator_action="residual",
                 feedforward={**FEEDFORWARD, "amp": [0.3]})


def test_residual_env_pickles_and_continues_bit_for_bit():
    import pickle

    env = gym.make("StepladderDecorator-v1", decorator_action="residual", feedforward=FEEDFORWARD,
                   theta3_max=0.2).unwrapped
    env.reset(seed=3)
    for _ in range(10):
        env.step(np.array([0.5], np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for k in range(10):
        a = np.array([0.4 * np.sin(k)], np.float32)
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2
