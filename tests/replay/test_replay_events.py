"""Events: bursts, hits, kills, losses and the outcome, from real engagements."""

from flightcombat.replay import engagement_events


def test_gun_kill_events(gun_kill):
    events = engagement_events(gun_kill.track)
    assert [(e.kind, e.seat, e.frame) for e in events] == [
        ("guns", "blue", 1), ("hit", "blue", 1), ("cease_fire", "blue", 38),
        ("kill", "blue", 38), ("outcome", None, 38),
    ]
    guns, hit, cease, kill, outcome = events
    assert guns.target == "red" and "range 500 m" in guns.text
    assert "380 rounds in 3.8 s" in cease.text and "1.00 -> 0.00" in cease.text
    assert kill.text == "blue shoots down red"
    assert outcome.text == "blue wins (killed) after 3.8 s" and outcome.reason == "killed"
    assert guns.time_s == 0.1 and outcome.time_s == gun_kill.track.duration_s
    assert {e.level for e in events} <= {"INFO", "DEBUG", "WARN"}


def test_losses_name_their_reason(over_g, out_of_arena):
    ev = engagement_events(over_g.track)
    assert [(e.kind, e.seat, e.reason) for e in ev] == [
        ("lost", "blue", "over_g"), ("outcome", None, "over_g")]
    assert ev[0].level == "ERROR" and "load-factor" in ev[0].text
    assert ev[1].text.startswith("red wins (over_g)")
    ev = engagement_events(out_of_arena.track)
    assert [(e.kind, e.seat, e.reason) for e in ev] == [
        ("lost", "red", "out_of_arena"), ("outcome", None, "out_of_arena")]
    assert ev[0].frame == out_of_arena.track.steps
