"""The ``extended`` preset: egocentric + body rates, sideslip, gun angle and the last action."""

import math

import numpy as np
import pytest

from flightcombat.jsbsim_env.actions import throttle_action
from flightcombat.jsbsim_env.dogfight import F16DogfightEnv
from flightcombat.jsbsim_env.observations import BODY_RATE_SCALE_RPS, EGOCENTRIC, EXTENDED


def _index(name: str) -> int:
    return [f.name for f in EXTENDED].index(name)


def test_extended_starts_with_the_egocentric_fields():
    assert [f.name for f in EXTENDED[: len(EGOCENTRIC)]] == [f.name for f in EGOCENTRIC]
    ego, ext = F16DogfightEnv(), F16DogfightEnv({"observation": "extended"})
    a, _ = ego.reset(seed=4)
    b, _ = ext.reset(seed=4)
    np.testing.assert_array_equal(a, b[: len(EGOCENTRIC)])


def test_last_action_is_the_trimmed_neutral_at_reset_then_the_action_flown():
    env = F16DogfightEnv({"observation": "extended"})
    obs, _ = env.reset(seed=1)
    last = obs[_index("last_throttle"):]
    trim = throttle_action(env.engagement.fighters[0].sim.trim_throttle_cmd)
    assert last.tolist() == pytest.approx([trim, -1.0, 0.0, 0.0, 0.0])
    action = np.array([0.3, 1.0, -0.25, 0.1, 2.0], np.float32)  # aileron clipped to 1
    obs, *_ = env.step(action)
    assert obs[_index("last_throttle"):].tolist() == pytest.approx([0.3, 1.0, -0.25, 0.1, 1.0])


def test_rates_sideslip_and_gun_angle_read_the_state():
    env = F16DogfightEnv({"observation": "extended"})
    env.reset(seed=2)
    for _ in range(10):
        obs, *_ = env.step(np.array([0.5, -1.0, -0.2, 0.0, 0.6], np.float32))
    view = env.engagement.views[0]
    assert obs[_index("roll_rate")] == pytest.approx(view.own.roll_rate_rps / BODY_RATE_SCALE_RPS,
                                                     rel=1e-5)
    assert abs(view.own.roll_rate_rps) > 0.1  # the aileron is rolling it: a real signal
    assert obs[_index("pitch_rate")] == pytest.approx(
        view.own.pitch_rate_rps / BODY_RATE_SCALE_RPS, rel=1e-5, abs=1e-7)
    assert obs[_index("sideslip")] == pytest.approx(view.own.beta_rad / 0.5, rel=1e-5, abs=1e-7)
    assert obs[_index("gun_angle")] == pytest.approx(view.geometry.gun_angle_rad / math.pi,
                                                     rel=1e-5)
