"""Rendering: rgb_array frames (shape, dtype, what they show), the human window (headless),
and gymnasium's RecordVideo."""

import gymnasium as gym
import numpy as np
import pytest

import stepladder_env
from stepladder_env import rendering
from stepladder_env.rendering import WalkerRenderer

IDS = stepladder_env.ENV_IDS
#: Actions that move each walker without ending its episode.
MOVING_ACTION = {
    "StepladderImpulse-v0": np.array([0.3, 0.0], np.float32),
    "StepladderDecorator-v0": np.array([0.8], np.float32),
    "StepladderDecorator-v1": np.array([0.3], np.float32),
    "StepladderDecorator-v2": np.array([0.3], np.float32),
    "StepladderStepper-v0": np.zeros(6, np.float32),  # a cycle of the periodic gait
    "CompassGait-v0": np.zeros(2, np.float32),
}


@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_frames(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (rendering.HEIGHT, rendering.WIDTH, 3)
    assert first.dtype == np.uint8
    action = MOVING_ACTION[env_id]
    for _ in range(4):
        assert not env.step(action)[2]
    later = env.render()
    assert later.shape == first.shape and later.dtype == np.uint8
    assert not np.array_equal(first, later)  # the walker moved
    assert later is not env.render()  # a fresh array each call
    env.close()


def colour_pixels(frame, colour):
    return int(np.all(frame == np.array(colour, np.uint8), axis=-1).sum())


def test_frame_shows_legs_ground_decorator_and_contacts():
    params = stepladder_env.Params.preset("stepladder").replace(slope=0.1)
    renderer = WalkerRenderer(params, draw_decorator=True)
    q = np.array([0.0, 0.0, 0.45, -0.25, 0.6])
    frame = renderer.frame(q, (1, 0), distance=1.25, t=3.5)
    for colour in (
        rendering.LEG_A,
        rendering.LEG_B,
        rendering.DECORATOR,
        rendering.HIP,
        rendering.GROUND,
        rendering.SKY,
        rendering.START_POST,
        rendering.TEXT,
    ):
        assert colour_pixels(frame, colour) > 20, colour
    assert colour_pixels(frame, rendering.FOOT_COLORS[1]) > 20  # foot A sticks: green
    assert colour_pixels(frame, rendering.FOOT_COLORS[0]) > 20  # foot B is off: grey
    sliding = renderer.frame(q, (2, 3))
    assert colour_pixels(sliding, rendering.FOOT_COLORS[2]) > 40
    # The ground slopes down in +x: its top edge is lower at the right of the frame.
    edge = [int(np.argmax(~np.all(frame[:, c] == rendering.SKY, axis=-1))) for c in (5, 595)]
    assert edge[0] < edge[1]


def test_without_decorator_none_is_drawn():
    renderer = WalkerRenderer(stepladder_env.Params.preset("goswami"), draw_decorator=False)
    frame = renderer.frame(np.array([0.0, 0.0, 0.3, -0.3, 0.0]), (1, 1))
    assert colour_pixels(frame, rendering.DECORATOR) == 0


def test_render_without_mode_warns_and_returns_none():
    env = gym.make("CompassGait-v0")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_human_mode_shows_a_window():
    env = gym.make("CompassGait-v0", render_mode="human")
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    assert env.render() is None
    env.close()
    env.close()  # closing twice is allowed


def test_record_video(tmp_path):
    env = gym.make("CompassGait-v0", render_mode="rgb_array", max_episode_steps=10)
    folder = tmp_path / "videos"
    env = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda e: e == 0)
    env.reset(seed=0)
    for _ in range(10):
        *_, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
        if terminated or truncated:
            break
    env.close()
    videos = list(folder.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_footprints_are_drawn_where_feet_touched_down():
    from stepladder_env.rendering import LEG_A, LEG_B

    env = gym.make("StepladderImpulse-v0", reset_noise=0.0)
    env.reset(seed=0)
    r = WalkerRenderer(env.unwrapped.params, draw_decorator=False)
    q = env.unwrapped._batch.q[0]
    feet = env.unwrapped._batch.feet[0]
    plain = r.frame(q, feet)
    marked = r.frame(q, feet, footprints=[(-0.3, 0), (1.2, 1), (50.0, 0)])  # the last off-screen
    changed = np.any(plain != marked, axis=2)
    assert changed.any()
    colours = {tuple(c) for c in marked[changed]}
    assert tuple(LEG_A) in colours and tuple(LEG_B) in colours
