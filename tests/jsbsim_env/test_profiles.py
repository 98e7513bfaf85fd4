import math

import pytest

from flightcombat.config import ConfigError
from flightcombat.jsbsim_env.geodesy import EnuFrame
from flightcombat.jsbsim_env.profiles import available_profiles, load_profile
from flightcombat.jsbsim_env.simulator import InitialCondition, Simulator
from flightcombat.jsbsim_env.units import M_TO_FT


def test_shipped_profiles_load():
    assert {"f16", "f15"} <= set(available_profiles())
    p = load_profile("f16")
    assert p.jsbsim_model == "f16"
    assert p.gun.rounds == 511
    assert p.limits.altitude_floor_m > 0


def test_unknown_aircraft_names_the_choices():
    with pytest.raises(ValueError, match=r"unknown aircraft 'mig29'.*available: .*f16"):
        load_profile("mig29")


def test_bad_key_and_bad_range_are_named(tmp_path):
    good = load_profile("f16").source
    text = open(good).read()
    bad_key = tmp_path / "bad_key.toml"
    bad_key.write_text(text.replace("rounds = 511", "rounds = 511\nroundz = 3"))
    with pytest.raises(ConfigError, match=r"unknown key 'gun.roundz'"):
        load_profile(bad_key)
    bad_range = tmp_path / "bad_range.toml"
    bad_range.write_text(text.replace("cone_half_angle_deg = 2.0", "cone_half_angle_deg = 90.0"))
    with pytest.raises(ConfigError, match=r"gun.cone_half_angle_deg = 90.0 is out of range"):
        load_profile(bad_range)


def test_unknown_jsbsim_model_is_a_clear_error(tmp_path):
    text = (
        open(load_profile("f16").source)
        .read()
        .replace('jsbsim_model = "f16"', 'jsbsim_model = "nope"')
    )
    path = tmp_path / "nope.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match="could not load model 'nope'"):
        Simulator(load_profile(path), EnuFrame(0.0, 0.0))


@pytest.mark.parametrize("name", ["f16", "f15"])
def test_airframe_trims_and_holds_level_flight_for_60_s(name):
    """The second airframe is in only if it trims and holds level flight for 60 s."""
    profile = load_profile(name)
    sim = Simulator(profile, EnuFrame(math.radians(37.0), math.radians(-116.0)))
    env = profile.envelope
    ic = InitialCondition(
        0.0,
        0.0,
        0.5 * (env.altitude_min_m + env.altitude_max_m),
        0.3,
        0.5 * (env.speed_min_mps + env.speed_max_mps),
    )
    s0 = sim.reset(ic)
    h0, v0 = s0.altitude_m, s0.airspeed_mps
    worst_ft = 0.0
    for _ in range(60):
        sim.run(120)  # fixed trimmed controls, no pilot
        s = sim.read_state()
        worst_ft = max(worst_ft, abs(s.altitude_m - h0) * M_TO_FT)
    assert s.finite
    assert worst_ft < 200.0, f"{name} drifted {worst_ft:.0f} ft in 60 s"
    assert abs(s.airspeed_mps - v0) < 10.0
    assert abs(math.degrees(s.roll_rad)) < 5.0


def test_trim_cache_round_trips_and_survives_damage(tmp_path, monkeypatch):
    from flightcombat.jsbsim_env.simulator import TRIM_CACHE_ENV, TrimTable

    monkeypatch.setenv(TRIM_CACHE_ENV, str(tmp_path))
    profile = load_profile("f16")
    frame = EnuFrame(math.radians(37.0), math.radians(-116.0))
    first = TrimTable(profile, frame, 120.0)
    values = first.lookup(5100.0, 243.0)
    files = list(tmp_path.glob("trim-f16-*.json"))
    assert len(files) == 1
    second = TrimTable(profile, frame, 120.0)
    assert len(second.nodes) == 4
    assert second.lookup(5100.0, 243.0) == values  # bit for bit, without solving
    files[0].write_text("{not json")
    third = TrimTable(profile, frame, 120.0)
    assert third.nodes == {}
    assert third.lookup(5100.0, 243.0) == values


def test_a_trim_node_is_the_same_bits_whatever_was_solved_before_it(monkeypatch):
    # A 180 s dogfight turns a 1e-15 difference in a start's trim into another fight: the
    # table must not depend on the order a process (or the cache's writer) needed its nodes.
    from flightcombat.jsbsim_env.simulator import TRIM_CACHE_ENV, TrimTable

    monkeypatch.setenv(TRIM_CACHE_ENV, "off")
    profile = load_profile("f16")
    frame = EnuFrame(math.radians(37.0), math.radians(-116.0))
    nodes = [(10, 8), (12, 20), (3, 5), (20, 15)]
    forward, backward = TrimTable(profile, frame, 120.0), TrimTable(profile, frame, 120.0)
    solved_forward = [forward._node(*n) for n in nodes]
    solved_backward = [backward._node(*n) for n in reversed(nodes)][::-1]
    assert solved_forward == solved_backward
