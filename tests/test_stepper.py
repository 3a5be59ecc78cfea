"""The contact-switched decorator controller walks StepladderDecorator-v1 (MODEL.md §8, §9)."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import stepladder_env  # noqa: F401 (registers the ids)
from stepladder_env.analysis import stepper as st
from stepladder_env.analysis.walking import measure_walking
from training.policies import DecoratorStepper

RECORD = Path(__file__).resolve().parents[1] / "docs" / "results" / "decorator_stepper.json"


def test_the_saved_gait_replays_and_walks():
    rec = json.loads(RECORD.read_text())
    setup = st.Setup(**rec["setup"])
    stepper = st.Stepper.from_dict(rec["controller"])
    assert stepper == st.DEFAULT
    row = rec["runs"][0]
    r = st.run(setup, [stepper], rec["seconds"])
    g = st.measure(r, 0, rec["settle_cycles"])
    # The gait is aperiodic (cycle times spread 40–65 %): its count in 80 s moves with the
    # core's rounding (22, then 19); ≥ 15 is one cycle per 5 s after settling.
    assert g.status == "ok" and g.cycles == row["cycles"] >= 15
    assert g.walking["label"] == row["label"] == "walks"
    np.testing.assert_allclose(g.walking["net_per_cycle"], row["net_per_cycle"], rtol=1e-9)
    np.testing.assert_allclose(g.walking["air_per_cycle"], row["air_per_cycle"], rtol=1e-9)
    # Both feet step, each ≥ 90 % of its advance in the air, ≥ 1 mm per cycle (§9).
    assert min(g.walking["net_per_cycle"]) > 0.3
    assert min(g.walking["air_share"]) > 0.95
    # The hip-pin decorator (v0's physics) does not walk with the same controller.
    hip = st.run(st.Setup(**{**rec["setup"], "mount": "hip"}), [stepper], 40.0)
    gh = st.measure(hip, 0, rec["settle_cycles"])
    assert gh.status != "ok" or gh.walking is None or gh.walking["label"] != "walks"


def test_the_stepper_policy_walks_the_gym_env():
    env = gym.make("StepladderDecorator-v1", control_dt=0.02, theta3_max=1.5, stance_half_angle=0.35,
                   reset_noise=0.0, max_episode_steps=2000)
    policy = DecoratorStepper(control_dt=0.02, theta3_max=1.5)
    obs, info = env.reset(seed=0)
    events, feet_s = [], []
    for k in range(2000):
        obs, _, terminated, _, info = env.step(policy(obs[None, :], k)[0].astype(np.float32))
        assert not terminated, info["failure"]
        if k >= 500:  # after settling (10 s)
            events.extend(info["events"])
        if k in (499, 1999):
            q = info["q"]
            feet_s.append((q[0], q[0] + 1.2 * (np.sin(q[2]) - np.sin(q[3]))))
    lifts_b = sum(1 for e in events if e["feet_before"][1] != "off" and e["feet_after"][1] == "off")
    m = measure_walking(events, feet_s[0], feet_s[1], max(lifts_b, 1))
    assert lifts_b >= 10
    assert m.label == "walks", m.summary()
    assert info["distance"] > 3.0  # 40 s at ~0.14 m/s


def test_stepper_targets_must_fit_the_action_scale():
    with pytest.raises(ValueError, match="theta3_max"):
        DecoratorStepper(control_dt=0.02, theta3_max=0.2)


def test_the_decorator_page_shows_the_records_numbers():
    """docs/decorator.md's controller table is the record's runs, as the page rounds them."""
    rec = json.loads(RECORD.read_text())
    page = (RECORD.parents[1] / "decorator.md").read_text(encoding="utf-8")
    for row in rec["runs"]:
        if "label" not in row:
            assert f"| {row['stance']:.2f} | {row['status']} |" in page
            continue
        net, air = row["net_per_cycle"], row["air_share"]
        expected = (f"| {row['stance']:.2f} | **{row['label']}** | {row['cycles']} | "
                    f"{1e3 * net[0]:.0f} / {1e3 * net[1]:.0f} mm | "
                    f"{100 * air[0]:.0f} % / {100 * air[1]:.0f} % | {row['speed']:.3f} m/s | "
                    f"{row['cost_of_transport']:.3f} | {row['cycle_time']:.2f} s "
                    f"({100 * row['cycle_time_spread']:.0f} %) |")
        assert expected in page, expected
