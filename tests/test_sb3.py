"""The stable-baselines3 VecEnv: agreement with SB3's DummyVecEnv of the single environment,
terminal observations and TimeLimit.truncated, seeding, the attribute API, and a short PPO
run under VecMonitor and VecNormalize."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

import stepladder_env
from stepladder_env.sb3 import StepladderVecEnv

IDS = stepladder_env.ENV_IDS


def lockstep(a, b, steps, seed):
    """Steps two VecEnvs with the same uniform random actions; asserts equal observations,
    rewards and dones; yields each step's (dones, infos of a, infos of b)."""
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        action = rng.uniform(-1, 1, (a.num_envs, *a.action_space.shape)).astype(np.float32)
        obs_a, rew_a, done_a, infos_a = a.step(action)
        obs_b, rew_b, done_b, infos_b = b.step(action)
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        np.testing.assert_array_equal(done_a, done_b)
        yield done_a, infos_a, infos_b


@pytest.mark.parametrize("env_id", IDS)
def test_matches_sb3_dummy_vec_env(env_id):
    """Same seeds, same actions: the batch and DummyVecEnv over gymnasium.make agree exactly,
    terminal observations and TimeLimit.truncated included."""
    limit = 6
    native = StepladderVecEnv(env_id, num_envs=3, seed=21, max_episode_steps=limit)
    dummy = DummyVecEnv([lambda: gym.make(env_id, max_episode_steps=limit)] * 3)
    dummy.seed(21)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    ended = 0
    for done_n, infos_n, infos_d in lockstep(native, dummy, 20, seed=0):
        for info_n, info_d in zip(infos_n, infos_d, strict=True):
            assert ("terminal_observation" in info_n) == ("terminal_observation" in info_d)
            if "terminal_observation" in info_d:
                np.testing.assert_array_equal(info_n["terminal_observation"], info_d["terminal_observation"])
                assert info_n["TimeLimit.truncated"] == info_d["TimeLimit.truncated"]
            for key in ("distance", "reward_progress", "energy", "failure", "mode"):
                assert info_n[key] == info_d[key], key
        ended += int(done_n.sum())
    assert ended >= 3


def test_info_dicts_are_the_rows_of_step_info():
    """Each env's dict (built in the Rust step) holds INFO_KEYS, failure and mode, in that
    order, as plain Python values equal to its row of step_info."""
    from stepladder_env.envs import decode_info
    from stepladder_env.sb3 import INFO_KEYS

    venv = StepladderVecEnv("StepladderImpulse-v0", num_envs=5, seed=2, max_episode_steps=4)
    venv.reset()
    assert venv.step_info == {}
    rng = np.random.default_rng(0)
    for _ in range(6):
        _, _, dones, infos = venv.step(rng.uniform(-1, 1, (5, 2)).astype(np.float32))
        for i, info in enumerate(infos):
            extra = ["terminal_observation", "TimeLimit.truncated"] if dones[i] else []
            assert list(info) == [*INFO_KEYS, "failure", "mode", *extra]
            row = decode_info(venv.step_info, i)
            for key in [*INFO_KEYS, "failure", "mode"]:
                assert info[key] == row[key] and type(info[key]) is type(row[key]), key


def test_step_types_and_reset_returns_obs_only():
    venv = StepladderVecEnv("StepladderDecorator-v0", num_envs=2, seed=0)
    obs = venv.reset()
    assert isinstance(obs, np.ndarray) and obs.shape == (2, 14) and obs.dtype == np.float32
    assert venv.reset_infos == [{}, {}]
    obs, rewards, dones, infos = venv.step(np.zeros((2, 1), np.float32))
    assert rewards.dtype == np.float32 and dones.dtype == np.bool_
    assert isinstance(infos, list) and len(infos) == 2
    assert infos[0]["mode"] in ("A", "B", "DS") and infos[0]["failure"] == ""


def test_terminal_observation_and_time_limit_flag():
    venv = StepladderVecEnv("CompassGait-v0", num_envs=2, seed=0, max_episode_steps=3, reset_noise=0.0)
    first = venv.reset()
    zero = np.zeros((2, 2), np.float32)
    venv.step(zero)
    venv.step(zero)
    obs, _, dones, infos = venv.step(zero)
    assert dones.all()
    np.testing.assert_array_equal(obs, first)  # same-step reset
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert not np.array_equal(info["terminal_observation"], first[0])

    venv = StepladderVecEnv("StepladderImpulse-v0", num_envs=2, seed=0)
    venv.reset()
    _, _, dones, infos = venv.step(np.array([[0.0, 1.0], [0.0, 0.0]], np.float32))
    np.testing.assert_array_equal(dones, [True, False])
    assert infos[0]["TimeLimit.truncated"] is False
    assert infos[0]["failure"] == "flight"
    assert "terminal_observation" not in infos[1]


@pytest.mark.parametrize("env_id", ["StepladderImpulse-v0", "StepladderDecorator-v1"])
def test_lean_info_mode_keeps_what_sb3_reads(env_id):
    """info_mode="lean": the same rollout as the full mode; ended envs get the full mode's dict
    (terminal observation and TimeLimit.truncated included), the others an empty one; the
    step's info arrays are in step_info in both modes. The default stays full."""
    assert StepladderVecEnv(env_id, num_envs=1).info_mode == "full"
    full = StepladderVecEnv(env_id, num_envs=4, seed=3, max_episode_steps=5)
    lean = StepladderVecEnv(env_id, num_envs=4, seed=3, max_episode_steps=5, info_mode="lean")
    np.testing.assert_array_equal(full.reset(), lean.reset())
    ended = 0
    for done_l, infos_f, infos_l in lockstep(full, lean, 12, seed=1):
        for i, (info_f, info_l) in enumerate(zip(infos_f, infos_l, strict=True)):
            if done_l[i]:
                assert info_l.keys() == info_f.keys()
                for key, value in info_f.items():
                    np.testing.assert_array_equal(info_l[key], value, err_msg=key)
                    assert type(info_l[key]) is type(value), key
            else:
                assert info_l == {}
        for key, column in lean.step_info.items():
            np.testing.assert_array_equal(column, full.step_info[key], err_msg=key)
        np.testing.assert_array_equal(lean.step_info["distance"], [f["distance"] for f in infos_f])
        ended += int(done_l.sum())
    assert ended >= 4


def test_lean_info_mode_under_vec_monitor():
    """VecMonitor's episode records (with the training's info keywords) are the same in both
    modes."""
    records = []
    for mode in ("full", "lean"):
        venv = VecMonitor(StepladderVecEnv("StepladderImpulse-v0", num_envs=3, seed=5, max_episode_steps=4,
                                           info_mode=mode),
                          info_keywords=("distance", "cost_of_transport", "failure"))
        venv.reset()
        rng = np.random.default_rng(2)
        episodes = []
        for _ in range(10):
            _, _, dones, infos = venv.step(rng.uniform(-1, 1, (3, 2)).astype(np.float32))
            for i in np.flatnonzero(dones):
                ep = infos[i]["episode"]
                episodes.append((i, ep["r"], ep["l"], ep["distance"], ep["cost_of_transport"], ep["failure"]))
        records.append(episodes)
    assert records[0]
    np.testing.assert_equal(records[0], records[1])


def test_seed_gives_env_i_seed_plus_i():
    venv = StepladderVecEnv("StepladderImpulse-v0", num_envs=3)
    assert venv.seed(40) == [40, 41, 42]
    obs = venv.reset()
    for i in range(3):
        single, _ = gym.make("StepladderImpulse-v0").reset(seed=40 + i)
        np.testing.assert_array_equal(obs[i], single)
    unseeded = venv.reset()  # the streams go on
    assert not np.array_equal(unseeded, obs)
    venv.seed(40)
    np.testing.assert_array_equal(venv.reset(), obs)


def test_attribute_api():
    venv = StepladderVecEnv("StepladderDecorator-v0", num_envs=3, seed=0, render_mode="rgb_array")
    assert venv.get_attr("render_mode") == ["rgb_array"] * 3
    assert venv.get_attr("config", indices=[1])[0]["actuation"] == "decorator"
    venv.set_attr("label", "left", indices=0)
    assert venv.get_attr("label", indices=0) == ["left"]
    with pytest.raises(AttributeError, match="label"):
        venv.get_attr("label", indices=1)
    with pytest.raises(AttributeError, match="config"):
        venv.set_attr("config", {})
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 3
    venv.reset()
    venv.step(np.ones((3, 1), np.float32))
    assert venv.env_method("events", indices=[2]) == [venv.events()[2]]
    frames = venv.env_method("render")
    assert len(frames) == 3 and frames[0].shape == (400, 600, 3)
    state = venv.env_method("state", indices=1)[0]
    assert state["q"].shape == (5,)
    tiled = venv.render()
    assert tiled.dtype == np.uint8 and tiled.ndim == 3


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"env_id": "CartPole-v1"}, ValueError, "env_id"),
        ({"num_envs": 0}, ValueError, "num_envs"),
        ({"num_envs": 1.5}, TypeError, "num_envs"),
        ({"seed": -1}, ValueError, "seed"),
        ({"control_dt": 0.0}, ValueError, "control_dt"),
        ({"render_mode": "human"}, ValueError, "render_mode"),
        ({"info_mode": "none"}, ValueError, "info_mode"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, error, name):
    with pytest.raises(error, match=name):
        StepladderVecEnv(**{"env_id": "StepladderImpulse-v0", "num_envs": 2, **kwargs})


def test_ppo_under_vec_monitor_and_vec_normalize(tmp_path):
    from stable_baselines3 import PPO

    venv = VecNormalize(
        VecMonitor(StepladderVecEnv("CompassGait-v0", num_envs=2, seed=0, max_episode_steps=20))
    )
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert len(model.ep_info_buffer) >= 2  # VecMonitor saw finished episodes
    assert all(np.isfinite(e["r"]) and e["l"] <= 20 for e in model.ep_info_buffer)
    assert venv.obs_rms.count > 256
    model.save(tmp_path / "ppo")
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    loaded = VecNormalize.load(
        str(tmp_path / "vecnormalize.pkl"), StepladderVecEnv("CompassGait-v0", num_envs=2, seed=1)
    )
    action, _ = PPO.load(tmp_path / "ppo", device="cpu").predict(loaded.reset(), deterministic=True)
    assert action.shape == (2, 2)
