"""A scripted gun pass, for the replay tests and the README's screenshot.

The scripted pilots of the env never bring their guns to bear, so the replay's shots, hits
and kills need a start that puts them there: blue ``separation_m`` behind red, ``step_up_m``
below it so that blue's nose (pitched up by its angle of attack) sits on red, both flying
straight and level at the same speed (``StraightOpponent``). With the defaults blue opens
fire on the first step and shoots red down after 3.8 s (38 steps). ``red_bank_deg`` makes red
turn gently instead (it then may escape).

    python -m flightcombat.replay.scenarios --rrd kill.rrd [--acmi kill.acmi]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import LevelTurnOpponent, StraightOpponent
from flightcombat.jsbsim_env.simulator import InitialCondition

#: The default pass (m, m/s): 500 m astern, 20 m below, 5 km, 240 m/s, heading north.
SEPARATION_M = 500.0
STEP_UP_M = 20.0
ALTITUDE_M = 5000.0
SPEED_MPS = 240.0


def fly_gun_pass(on_step: Callable[[Engagement], None] | None = None, *,
                 config: DogfightConfig | None = None, engagement: Engagement | None = None,
                 separation_m: float = SEPARATION_M, step_up_m: float = STEP_UP_M,
                 red_bank_deg: float | None = None, seed: int = 0) -> Engagement:
    """Fly the pass to its end, calling ``on_step`` after the reset and after every step."""
    eng = engagement or Engagement(config or DogfightConfig(max_duration_s=60.0))
    starts = (InitialCondition(0.0, 0.0, ALTITUDE_M, 0.0, SPEED_MPS),
              InitialCondition(0.0, separation_m, ALTITUDE_M + step_up_m, 0.0, SPEED_MPS))
    eng.reset(np.random.default_rng(seed), starts=starts)
    blue = StraightOpponent()
    red = StraightOpponent() if red_bank_deg is None else LevelTurnOpponent(red_bank_deg)
    blue.reset(seed)
    red.reset(seed + 1)
    if on_step:
        on_step(eng)
    while True:
        out = eng.step(blue.act(None, eng.views[0]), red.act(None, eng.views[1]))
        if on_step:
            on_step(eng)
        if out.terminated or out.truncated:
            return eng


def main(argv: list[str] | None = None) -> int:
    from flightcombat.replay import EngagementRecorder, write_acmi, write_rrd

    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rrd", help="rerun recording to write")
    p.add_argument("--acmi", help="Tacview ACMI file to write")
    p.add_argument("--red-bank", type=float, help="red turns at this bank (deg) instead")
    args = p.parse_args(argv)
    recorder = EngagementRecorder(("straight", "straight" if args.red_bank is None
                                   else f"level_turn {args.red_bank:g} deg"), seed=0)
    fly_gun_pass(recorder, red_bank_deg=args.red_bank)
    track = recorder.track()
    if args.rrd:
        print(write_rrd(track, args.rrd))
    if args.acmi:
        print(write_acmi(track, args.acmi))
    print(f"{track.title()}: {track.winner} ({track.reason}) after {track.duration_s:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
