"""The native vector environment: make_vec, the autoreset modes against Gymnasium's own
SyncVectorEnv of the single environment, final observations, truncation, seeds, threads."""

import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import stepladder_env
from stepladder_env import _core
from stepladder_env.vector import StepladderVectorEnv

IDS = stepladder_env.ENV_IDS


def random_actions(env, steps, seed=0):
    rng = np.random.default_rng(seed)
    shape = (steps, *env.action_space.shape)
    return rng.uniform(-1, 1, shape).astype(np.float32)


def test_make_vec_builds_the_native_vector_env():
    env = gym.make_vec("StepladderDecorator-v0", num_envs=3)
    assert isinstance(env, StepladderVectorEnv)
    assert env.num_envs == 3
    assert env.max_episode_steps == 400  # the registered limit, passed by make_vec
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.single_observation_space.shape == (14,)
    assert env.observation_space.shape == (3, 14)
    assert env.action_space.shape == (3, 1)
    obs, info = env.reset(seed=0)
    assert obs.shape == (3, 14) and obs.dtype == np.float32
    assert obs in env.observation_space
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs.dtype == np.float32
    assert reward.shape == (3,) and reward.dtype == np.float64
    assert terminated.dtype == np.bool_ and truncated.dtype == np.bool_
    assert info["q"].shape == (3, 5)
    assert info["_q"].all()
    assert info["failure"].dtype == np.uint8
    env.close()


def test_make_vec_passes_options_and_step_limit():
    env = gym.make_vec("CompassGait-v0", num_envs=2, max_episode_steps=7, control_dt=0.02)
    assert env.max_episode_steps == 7
    assert env.config["control_dt"] == 0.02
    assert env.metadata["render_fps"] == pytest.approx(50.0)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_matches_gymnasium_sync_vector_env(env_id, mode):
    """Same seeds, same actions: the native batch and Gymnasium's SyncVectorEnv of the single
    environment agree bit for bit, autoresets and final observations included."""
    kwargs = {"num_envs": 3, "max_episode_steps": 6}
    native = gym.make_vec(env_id, autoreset_mode=mode, **kwargs)
    sync = gym.make_vec(env_id, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kwargs)
    for env in (native, sync):
        assert env.metadata["autoreset_mode"] == mode
    obs_n, _ = native.reset(seed=42)
    obs_s, _ = sync.reset(seed=42)
    np.testing.assert_array_equal(obs_n, obs_s)
    ended = 0
    for action in random_actions(native, 20):
        out_n = native.step(action)
        out_s = sync.step(action)
        for a, b in zip(out_n[:4], out_s[:4], strict=True):
            np.testing.assert_array_equal(a, b)
        info_n, info_s = out_n[4], out_s[4]
        if mode == AutoresetMode.SAME_STEP and "_final_obs" in info_s:
            np.testing.assert_array_equal(info_n["_final_obs"], info_s["_final_obs"])
            for i in np.flatnonzero(info_s["_final_obs"]):
                np.testing.assert_array_equal(info_n["final_obs"][i], info_s["final_obs"][i])
                for key in ("distance", "reward_progress", "energy"):
                    assert info_n["final_info"][key][i] == info_s["final_info"][key][i]
        ended += int(np.sum(out_n[2] | out_n[3]))
    assert ended >= 3  # the step limit (and failures) did reset envs


def test_next_step_autoreset_semantics():
    env = gym.make_vec("CompassGait-v0", num_envs=2, max_episode_steps=3, reset_noise=0.0)
    first, _ = env.reset(seed=0)
    zero = np.zeros((2, 2), np.float32)
    for _ in range(2):
        _, _, terminated, truncated, _ = env.step(zero)
        assert not terminated.any() and not truncated.any()
    final, reward, terminated, truncated, _ = env.step(zero)
    assert truncated.all() and not terminated.any()
    assert not np.array_equal(final, first)  # the final observation comes with the flag
    obs, reward, terminated, truncated, info = env.step(zero)  # this call resets
    np.testing.assert_array_equal(obs, first)  # no noise: the same start
    np.testing.assert_array_equal(reward, 0.0)
    assert not terminated.any() and not truncated.any()
    assert not info["_distance"].any()  # those entries belong to the ended episode
    obs, _, _, truncated, info = env.step(zero)
    assert not truncated.any() and info["_distance"].all()


def test_same_step_autoreset_semantics():
    env = gym.make_vec(
        "CompassGait-v0",
        num_envs=2,
        max_episode_steps=3,
        reset_noise=0.0,
        autoreset_mode="SameStep",
    )
    first, _ = env.reset(seed=0)
    zero = np.zeros((2, 2), np.float32)
    env.step(zero)
    _, _, _, _, info = env.step(zero)
    assert "final_obs" not in info
    obs, reward, terminated, truncated, info = env.step(zero)
    assert truncated.all() and not terminated.any()
    np.testing.assert_array_equal(obs, first)  # already the next episode
    assert info["_final_obs"].all() and info["_final_info"].all()
    assert not np.array_equal(info["final_obs"][0], first[0])
    assert info["final_info"]["distance"][0] > 0.0
    assert (reward != 0.0).all()  # the reward of the final step


def test_termination_is_reported_and_reset():
    env = gym.make_vec("StepladderImpulse-v0", num_envs=3)
    env.reset(seed=0)
    throw = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 1.0]], np.float32)
    _, reward, terminated, truncated, info = env.step(throw)
    np.testing.assert_array_equal(terminated, [True, False, True])
    assert not truncated.any()
    assert stepladder_env.FAILURE_NAMES[int(info["failure"][0])] == "flight"
    assert info["failure"][1] == 0
    events = env.events()
    assert events[0][-1]["type"] == "flight"
    _, reward, terminated, _, _ = env.step(np.zeros((3, 2), np.float32))
    assert reward[0] == 0.0 and reward[2] == 0.0 and not terminated.any()


def test_disabled_autoreset_and_reset_mask():
    env = gym.make_vec("StepladderImpulse-v0", num_envs=2, autoreset_mode=AutoresetMode.DISABLED)
    env.reset(seed=0)
    env.step(np.array([[0.0, 1.0], [0.0, 0.0]], np.float32))
    obs, _, terminated, _, _ = env.step(np.zeros((2, 2), np.float32))
    assert terminated[0]  # stays failed: nothing resets it
    moved = obs[1].copy()
    obs, _ = env.reset(options={"reset_mask": np.array([True, False])})
    np.testing.assert_array_equal(obs[1], moved)
    assert obs[0, 10] == 1.0 and obs[0, 11] == 1.0  # standing again


@pytest.mark.parametrize("env_id", IDS)
def test_env_i_is_the_single_env_seeded_with_seed_plus_i(env_id):
    vec = gym.make_vec(env_id, num_envs=3, max_episode_steps=400)
    obs, _ = vec.reset(seed=100)
    actions = random_actions(vec, 8)
    vec_obs = [vec.step(a)[0] for a in actions]
    for i in range(3):
        single = gym.make(env_id)
        o, _ = single.reset(seed=100 + i)
        np.testing.assert_array_equal(o, obs[i])
        done = False
        for k, a in enumerate(actions):
            if done:  # next-step autoreset: the RNG stream goes on
                o, _ = single.reset()
                done = False
            else:
                o, _, terminated, truncated, _ = single.step(a[i])
                done = terminated or truncated
            np.testing.assert_array_equal(o, vec_obs[k][i])


def test_results_do_not_depend_on_the_thread_count():
    runs = []
    for threads in (1, 2):
        env = gym.make_vec("StepladderDecorator-v0", num_envs=40, num_threads=threads, max_episode_steps=10)
        out = [env.reset(seed=7)[0]]
        for a in random_actions(env, 25, seed=3):
            obs, reward, terminated, truncated, info = env.step(a)
            out += [obs, reward, terminated, truncated, info["q"], info["energy"]]
        runs.append(out)
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)


def test_seed_list_and_unseeded_resets():
    env = gym.make_vec("StepladderImpulse-v0", num_envs=2)
    a, _ = env.reset(seed=[5, 9])
    single = gym.make("StepladderImpulse-v0")
    np.testing.assert_array_equal(a[1], single.reset(seed=9)[0])
    b, _ = env.reset()
    assert not np.array_equal(a, b)


def test_rgb_array_render_gives_a_frame_per_env():
    env = gym.make_vec("StepladderDecorator-v0", num_envs=2, render_mode="rgb_array")
    env.reset(seed=0)
    frames = env.render()
    assert len(frames) == 2
    assert all(f.shape == (400, 600, 3) and f.dtype == np.uint8 for f in frames)
    env.step(np.ones((2, 1), np.float32))
    moved = env.render()
    assert not np.array_equal(frames[0], moved[0])


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"num_envs": 0}, ValueError, "num_envs"),
        ({"num_envs": 2.5}, TypeError, "num_envs"),
        ({"autoreset_mode": "Sometimes"}, ValueError, "autoreset_mode"),
        ({"max_episode_steps": 0}, ValueError, "max_episode_steps"),
        ({"render_mode": "human"}, ValueError, "render_mode"),
        ({"gait": "hop"}, ValueError, "gait"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, error, name):
    with pytest.raises(error, match=name):
        StepladderVectorEnv(**{"num_envs": 2, **kwargs})


@pytest.mark.parametrize("env_id", ["StepladderImpulse-v0", "StepladderDecorator-v1"])
def test_step_with_reset_is_the_step_then_the_reset(env_id):
    """`TaskBatch.step_episodes` with the next-step autoreset (the native env's, in one call,
    on the worker threads) gives, bit for bit, what the step followed by `reset(None, mask)`
    of those envs gave: observations, states and the next steps, over many episodes."""
    config = gym.make_vec(env_id, num_envs=1).unwrapped.config
    fused, split = (_core.TaskBatch(config, 64, 7, 2) for _ in range(2))
    fused.reset(None, None)
    split.reset(None, None)
    rng = np.random.default_rng(1)
    elapsed, pending = np.zeros(64, np.int64), np.zeros(64, bool)
    resets = 0
    for _ in range(40):
        actions = rng.uniform(-1, 1, (64, fused.act_dim))
        ended = pending.copy()
        obs_f, reward_f, term_f, _, info_f, reset, _ = fused.step_episodes(
            actions, elapsed, pending, None, "NextStep")
        np.testing.assert_array_equal(reset, ended)
        obs_s, reward_s, term_s, _ = split.step(actions)
        if ended.any():
            obs_s[ended] = split.reset(None, ended)[ended]
            np.testing.assert_array_equal(reward_f[ended], 0.0)
            assert not term_f[ended].any()
            np.testing.assert_array_equal(info_f["t"][ended], 0.0)
        keep = ~ended
        np.testing.assert_array_equal(obs_f, obs_s)
        np.testing.assert_array_equal(reward_f[keep], reward_s[keep])
        np.testing.assert_array_equal(term_f[keep], term_s[keep])
        np.testing.assert_array_equal(fused.get_state(), split.get_state())
        np.testing.assert_array_equal(pending, term_f & keep)
        resets += int(ended.sum())
    assert resets >= 20


def test_dop853_is_an_option_of_every_env():
    """``integrator="dop853"`` (opt-in) reaches the batch and its config; the default stays
    DOPRI5. Its accuracy: tests/test_fast_vs_reference.py and rust/tests/ledger.rs."""
    for options, name in (({}, "dopri5"), ({"integrator": "dop853", "rtol": 1e-7}, "dop853")):
        env = gym.make_vec("StepladderDecorator-v1", num_envs=4, **options)
        assert env.unwrapped.config["integrator"] == name
        env.reset(seed=0)
        for action in random_actions(env, 5):
            obs, *_ = env.step(action)
        assert np.isfinite(obs).all()
    assert env.unwrapped.config["rtol"] == 1e-7


def test_bad_actions_and_seeds_name_the_argument():
    env = gym.make_vec("CompassGait-v0", num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="actions"):
        env.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="actions"):
        env.step(np.full((2, 2), np.inf))
    with pytest.raises(TypeError, match="seed"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.array([1, 0])})


def test_step_info_state_is_the_batch_state_after_the_step():
    """info's t, q, qd, feet and support come from the workers' per-env outputs: they must be
    the state the batch holds after the step (some envs sliding, some in flight)."""
    batch = _core.TaskBatch({"impulse_max": 6.0}, 64, 3, 2)
    batch.reset()
    rng = np.random.default_rng(0)
    seen_support = set()
    for _ in range(20):
        _, _, terminated, info = batch.step(rng.uniform(-1, 1, (64, 2)))
        assert np.array_equal(info["t"], batch.t)
        assert np.array_equal(info["q"], batch.q)
        assert np.array_equal(info["qd"], batch.qd)
        assert np.array_equal(info["feet"], batch.feet)
        names = [_core.SUPPORT_NAMES[s] for s in info["support"].tolist()]
        assert names == batch.mode
        seen_support.update(names)
        if terminated.any():
            batch.reset(mask=terminated)
    assert len(seen_support) >= 2, seen_support


def test_step_seconds_counts_the_rust_step_only():
    batch = _core.TaskBatch(None, 8, 0, 1)
    batch.reset()
    assert batch.step_seconds == 0.0
    t0 = time.perf_counter()
    for _ in range(5):
        batch.step(np.zeros((8, 2)))
    wall = time.perf_counter() - t0
    batch.reset()  # not a step: not counted
    assert 0.0 < batch.step_seconds < wall


def test_step_episodes_is_the_step_with_the_bookkeeping():
    """TaskBatch.step_episodes: the same physics as step (same bits), the counters updated in
    the caller's arrays, and bad arrays or modes named."""
    a, b = _core.TaskBatch(None, 4, 5, 1), _core.TaskBatch(None, 4, 5, 1)
    elapsed, pending = np.zeros(4, np.int64), np.zeros(4, np.bool_)
    actions = np.full((4, 2), 0.3)
    for k in range(3):
        obs_a, rew_a, term_a, info_a = a.step(actions)
        obs_b, rew_b, term_b, trunc, info_b, reset, final = b.step_episodes(
            actions, elapsed, pending, 2, "Disabled", True)
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        np.testing.assert_array_equal(term_a, term_b)
        assert list(info_b) == [x for key in info_a for x in (key, f"_{key}")]
        for key, value in info_a.items():
            np.testing.assert_array_equal(value, info_b[key], err_msg=key)
            assert info_b[f"_{key}"].dtype == np.bool_ and info_b[f"_{key}"].all()
        assert not np.shares_memory(info_b["_q"], info_b["_t"])  # each mask its own memory
        np.testing.assert_array_equal(elapsed, k + 1)
        np.testing.assert_array_equal(trunc, k + 1 >= 2)
        assert not reset.any() and final is None and not pending.any()
    for kwargs, error, name in [
        ({"elapsed": np.zeros(4, np.int32)}, TypeError, "elapsed"),
        ({"elapsed": np.zeros(3, np.int64)}, ValueError, "elapsed"),
        ({"pending": np.zeros(4, np.int64)}, TypeError, "pending"),
        ({"autoreset": "Sometimes"}, ValueError, "autoreset"),
        ({"max_episode_steps": 0}, ValueError, "max_episode_steps"),
    ]:
        args = {"elapsed": elapsed, "pending": pending, **kwargs}
        with pytest.raises(error, match=name):
            b.step_episodes(actions, **args)
    ro = np.zeros(4, np.int64)
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="elapsed"):
        b.step_episodes(actions, ro, pending)


def test_flow_evaluations_count_the_integrators_work():
    """`TaskBatch.flow_evaluations` (the bandwidth table's measure) sums the envs' flow
    evaluations: it grows with every step, and under the same random targets the decorator task
    by DOP853 (-v2) takes fewer than by DOPRI5 (-v1), as the drive's transients set the step."""
    counts = {}
    for env_id in ("StepladderDecorator-v1", "StepladderDecorator-v2"):
        env = gym.make_vec(env_id, num_envs=32)
        env.reset(seed=0)
        batch = env.unwrapped._batch
        rng = np.random.default_rng(0)
        seen = [batch.flow_evaluations]
        for _ in range(10):
            env.step(rng.uniform(-1, 1, (32, 1)).astype(np.float32))
            seen.append(batch.flow_evaluations)
        assert (np.diff(seen) > 0).all(), seen
        counts[env_id] = (seen[-1] - seen[0]) / (10 * 32)
        env.close()
    assert counts["StepladderDecorator-v2"] < 0.8 * counts["StepladderDecorator-v1"], counts
