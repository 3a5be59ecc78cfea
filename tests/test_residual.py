"""PPO's residual on the stepper (training.residual): a zero residual is the stepper."""

import numpy as np

from stepladder_env.sb3 import StepladderVecEnv
from training.policies import DecoratorStepper
from training.residual import StepperResidualVecEnv

OPTIONS = {"control_dt": 0.02, "theta3_max": 1.5, "stance_half_angle": 0.35, "reset_noise": 0.0}


def test_a_zero_residual_is_the_stepper():
    plain = StepladderVecEnv("StepladderDecorator-v1", num_envs=2, seed=0, max_episode_steps=150, **OPTIONS)
    wrapped = StepperResidualVecEnv(
        StepladderVecEnv("StepladderDecorator-v1", num_envs=2, seed=0, max_episode_steps=150, **OPTIONS),
        control_dt=0.02, theta3_max=1.5, residual_max=0.2)
    assert wrapped.observation_space.shape == (14 + 7,)
    stepper = DecoratorStepper(0.02, 1.5)
    obs_p, obs_w = plain.reset(), wrapped.reset()
    np.testing.assert_array_equal(obs_w[:, :14], obs_p)
    np.testing.assert_array_equal(obs_w[:, 14:20], np.tile(np.eye(6)[0], (2, 1)))
    saw_done = False
    for k in range(400):  # past an episode end (150 decisions): both restart the stepper
        obs_p, r_p, d_p, info_p = plain.step(stepper(obs_p, k).astype(np.float32))
        if d_p.any():
            stepper.reset(obs_p, d_p)
            saw_done = True
            assert info_p[0]["terminal_observation"].shape == (14,)
        obs_w, r_w, d_w, info_w = wrapped.step(np.zeros((2, 1), np.float32))
        np.testing.assert_array_equal(obs_w[:, :14], obs_p)
        np.testing.assert_array_equal(r_w, r_p)
        np.testing.assert_array_equal(d_w, d_p)
        if d_w.any():
            assert info_w[0]["terminal_observation"].shape == (21,)
    assert saw_done


def test_the_residual_moves_the_target():
    """A full residual (a = 1) tracks 0.2 rad above the stepper's target: after three control
    periods θ3 is ahead of the zero-residual run's by what the drive closes of 0.2 rad."""
    theta3 = []
    for a in (0.0, 1.0):
        venv = StepperResidualVecEnv(
            StepladderVecEnv("StepladderDecorator-v1", num_envs=1, seed=0, **OPTIONS),
            control_dt=0.02, theta3_max=1.5, residual_max=0.2)
        venv.reset()
        for _ in range(3):
            obs, *_ = venv.step(np.full((1, 1), a, np.float32))
        theta3.append(float(obs[0, 2]))
    # Critically damped at ω = 15 rad/s for 0.06 s: 1 − (1 + ωt) e^{−ωt} ≈ 0.23 of the step.
    assert 0.03 < theta3[1] - theta3[0] < 0.2
