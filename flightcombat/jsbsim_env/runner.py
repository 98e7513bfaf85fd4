"""Fly one engagement between two pilots (anything with the ``Opponent`` protocol).

Used by ``flightcombat fly`` and the demo, and by tools that need every frame (a recorder
passes ``on_step``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import Opponent


@dataclass
class EngagementResult:
    winner: str  # "blue", "red" or "draw"
    reason: str
    duration_s: float
    steps: int
    start: str
    seed: int | None
    blue_health: float
    red_health: float
    blue_rounds_fired: int
    red_rounds_fired: int
    returns: dict = field(default_factory=dict)

    def summary(self) -> str:
        who = "draw" if self.winner == "draw" else f"{self.winner} wins"
        article = "an" if self.start[:1] in "aeiou" else "a"
        return (
            f"{who} ({self.reason}) after {self.duration_s:.1f} s"
            f" from {article} {self.start} start;"
            f" health blue {self.blue_health:.2f} red {self.red_health:.2f};"
            f" rounds fired blue {self.blue_rounds_fired} red {self.red_rounds_fired}"
        )


def _act(pilot: Opponent, eng: Engagement, seat: int) -> np.ndarray:
    return pilot.act(eng.observation_for(seat, pilot), eng.views[seat])


def fly_engagement(
    blue: Opponent,
    red: Opponent,
    config: DogfightConfig | None = None,
    *,
    seed: int | None = None,
    start: str | None = None,
    engagement: Engagement | None = None,
    on_step: Callable[[Engagement], None] | None = None,
) -> EngagementResult:
    """Fly until the engagement ends; ``on_step`` sees the engagement after reset and each step."""
    eng = engagement or Engagement(config)
    rng = np.random.default_rng(seed)
    eng.reset(rng, kind=start)
    seeds = rng.integers(2**31 - 1, size=2)
    blue.reset(int(seeds[0]))
    red.reset(int(seeds[1]))
    if on_step:
        on_step(eng)
    returns = {"blue": 0.0, "red": 0.0}
    while True:
        out = eng.step(_act(blue, eng, 0), _act(red, eng, 1))
        returns["blue"] += eng.reward(0)
        returns["red"] += eng.reward(1)
        if on_step:
            on_step(eng)
        if out.terminated or out.truncated:
            break
    b, r = eng.fighters
    return EngagementResult(
        winner=out.winner or "draw",
        reason=out.reason or "",
        duration_s=eng.step_count * eng.decision_dt_s,
        steps=eng.step_count,
        start=eng.start_kind,
        seed=seed,
        blue_health=b.health,
        red_health=r.health,
        blue_rounds_fired=b.profile.gun.rounds - b.gun.rounds,
        red_rounds_fired=r.profile.gun.rounds - r.gun.rounds,
        returns=returns,
    )
