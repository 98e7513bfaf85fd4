"""The frame buffer: one frame per step plus the start, the env's values, and no side effects."""

import dataclasses

import numpy as np
import pytest

from flightcombat.envs import make_opponent
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.rewards import PostureConfig, RewardConfig
from flightcombat.jsbsim_env.runner import fly_engagement
from flightcombat.replay import EngagementRecorder, record_episode


def test_one_frame_per_step_plus_the_start(gun_kill):
    t = gun_kill.track
    assert t.steps == gun_kill.steps == 38
    assert t.n_frames == 39
    np.testing.assert_allclose(t.time_s, np.arange(39) * 0.1, atol=1e-12)
    assert (t.winner, t.reason, t.terminated, t.truncated) == ("blue", "killed", True, False)
    assert t.red.end_reason == "killed" and t.blue.end_reason is None


def test_values_equal_the_envs(gun_kill):
    t, env = gun_kill.track, gun_kill.env
    for i, s in enumerate(t.seats):
        np.testing.assert_array_equal(s.position_enu_m, np.array(env.position[i]))
        np.testing.assert_array_equal(s.altitude_m, env.altitude_m[i])
        np.testing.assert_array_equal(np.stack([s.lat_rad, s.lon_rad], 1), env.lat_lon_rad[i])
        np.testing.assert_array_equal(np.stack([s.roll_rad, s.pitch_rad, s.yaw_rad], 1),
                                      env.euler_rad[i])
        np.testing.assert_array_equal(s.health, env.health[i])
        np.testing.assert_array_equal(s.rounds, env.rounds[i])
    # The gun: blue fired on every step, red never; red's health falls to 0.
    assert t.blue.firing[1:].all() and not t.blue.firing[0]
    assert not t.red.firing.any()
    assert t.blue.rounds[0] - t.blue.rounds[-1] == t.blue.rounds_fired.sum() == 380
    assert t.red.health[-1] == 0.0 and np.all(np.diff(t.red.health) <= 0)


@pytest.fixture(scope="module")
def shaped_config():
    """Posture shaping is stateful: a second reward() call per step would change it."""
    reward = RewardConfig(posture=PostureConfig(enabled=True))
    return DogfightConfig(max_duration_s=20.0, reward=reward)


def test_recording_changes_nothing_and_rewards_match_the_returns(shaped_config):
    eng = Engagement(shaped_config)

    def fly(on_step=None):
        return fly_engagement(make_opponent("level_turn"), make_opponent("straight"),
                              shaped_config, seed=3, start="neutral", engagement=eng,
                              on_step=on_step)

    plain = fly()
    rec = EngagementRecorder(("level_turn", "straight"), seed=3)
    recorded = fly(rec)
    # Same fight. (JSBSim's reset leaves ~1e-14 rad residues that depend on the executive's
    # history, so two flights of one seed agree to ~1e-15 in the returns, not to the bit;
    # the recorder adds nothing to that.)
    a, b = dataclasses.asdict(recorded), dataclasses.asdict(plain)
    ra, rb = a.pop("returns"), b.pop("returns")
    assert a == b
    assert ra == pytest.approx(rb, rel=1e-12, abs=1e-12)
    track = rec.track()
    assert track.steps == recorded.steps == 200
    assert np.isnan(track.blue.reward[0]) and np.isnan(track.red.reward[0])
    # Exactly the env's rewards, step by step: their sums are fly_engagement's returns.
    assert track.blue.reward[1:].sum() == pytest.approx(recorded.returns["blue"], abs=1e-9)
    assert track.red.reward[1:].sum() == pytest.approx(recorded.returns["red"], abs=1e-9)
    assert track.start_kind == "neutral" and track.seed == 3


def test_same_engagement_same_identity(short_engagement):
    tracks = []
    for seed in (5, 5, 6):
        _, tr = record_episode(make_opponent("level_turn"), make_opponent("straight"),
                               seed=seed, start="head_on", engagement=short_engagement,
                               pilots=("level_turn", "straight"))
        tracks.append(tr)
    assert tracks[0].identity() == tracks[1].identity() != tracks[2].identity()
    np.testing.assert_allclose(tracks[0].blue.position_enu_m, tracks[1].blue.position_enu_m,
                               rtol=0, atol=1e-6)
    assert tracks[0].blue.pilot == "level_turn" and tracks[0].steps == 100


def test_misuse_is_an_error_that_says_what_to_do(gun_kill, engagement):
    rec = EngagementRecorder()
    with pytest.raises(RuntimeError, match="nothing recorded"):
        rec.track()
    engagement.reset(np.random.default_rng(0))
    rec(engagement)
    engagement.step(np.zeros(5), np.zeros(5))
    engagement.step(np.zeros(5), np.zeros(5))
    with pytest.raises(RuntimeError, match="once after reset and once after every step"):
        rec(engagement)
    engagement.reset(np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="clear"):
        rec(engagement)
    rec.clear()
    rec(engagement)
    assert rec.n_frames == 1
    late = EngagementRecorder()
    engagement.step(np.zeros(5), np.zeros(5))
    with pytest.raises(RuntimeError, match="once after reset"):
        late(engagement)
