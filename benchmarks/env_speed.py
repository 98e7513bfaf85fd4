"""Speed of F16Dogfight-v0 against its JSBSim floor, measured in the same run.

The floor is the bare ``FGFDMExec.run()`` calls one env step needs (2 aircraft x substeps,
12 at 10 Hz decisions). The env step includes both aircraft, the opponent's pilot, geometry,
guns, observations, reward and termination. Reset covers both aircraft (warm trim table);
each loads a fresh JSBSim executive per aircraft (``Simulator.reset``: a reused one kept
history that changed seeded fights), so it is reported against the steps of a standard
180 s engagement rather than in run() calls.

Repetitions are interleaved (floor, env, floor, env, ...) and the median ratio is reported,
so a noisy shared machine moves both sides of the ratio together.

    python benchmarks/env_speed.py [--reps 15] [--steps 300]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from flightcombat.jsbsim_env.dogfight import F16DogfightEnv

#: Target from the issue: env step within 1.25x of its floor. Its reset target (under 1 ms,
#: met by reusing the executives) was given up for resets that do not depend on the flights
#: before (~10 ms per aircraft to load a fresh executive); the reset is held instead to a small
#: share of the engagement it starts.
STEP_RATIO_TARGET = 1.25
RESET_SHARE_TARGET = 0.02
#: Decision steps of the standard engagement (180 s at 10 Hz).
ENGAGEMENT_STEPS = 1800


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()

    env = F16DogfightEnv()
    substeps = env.engagement.substeps
    action = np.zeros(5, dtype=np.float32)
    for f in env.engagement.fighters:  # no trim solves inside the timed resets
        f.sim.trim_table.fill_envelope()

    floors, steps, ratios, resets = [], [], [], []
    for rep in range(args.reps):
        env.reset(seed=rep)
        fdms = [f.sim.fdm for f in env.engagement.fighters]  # each reset loads fresh ones
        n = 0
        t0 = time.perf_counter()
        for _ in range(args.steps):
            _, _, term, trunc, _ = env.step(action)
            n += 1
            if term or trunc:
                break
        step_s = (time.perf_counter() - t0) / n

        t0 = time.perf_counter()
        for _ in range(n):
            for fdm in fdms:
                for _ in range(substeps):
                    fdm.run()
        floor_s = (time.perf_counter() - t0) / n

        t0 = time.perf_counter()
        for k in range(20):
            env.reset(seed=k)
        resets.append((time.perf_counter() - t0) / 20)
        steps.append(step_s)
        floors.append(floor_s)
        ratios.append(step_s / floor_s)

    load = os.getloadavg()[0]
    step_us = statistics.median(steps) * 1e6
    floor_us = statistics.median(floors) * 1e6
    ratio = statistics.median(ratios)
    reset_ms = statistics.median(resets) * 1e3
    print(
        f"F16Dogfight-v0 at {env.config.decision_rate_hz:g} Hz ({substeps} substeps x 2 aircraft),"
        f" {args.reps} reps x {args.steps} steps, load average {load:.2f}"
    )
    print(
        f"  JSBSim floor   {floor_us:8.0f} us/step ({floor_us / (2 * substeps):.1f} us per run())"
    )
    print(f"  env step       {step_us:8.0f} us/step")
    print(
        f"  ratio          {ratio:8.3f}x   (target <= {STEP_RATIO_TARGET}x:"
        f" {'met' if ratio <= STEP_RATIO_TARGET else 'MISSED'})"
    )
    share = statistics.median(resets) / (ENGAGEMENT_STEPS * statistics.median(steps))
    verdict = "met" if share <= RESET_SHARE_TARGET else "MISSED"
    print(
        f"  reset          {reset_ms:8.3f} ms      ({share:.1%} of a 180 s engagement's"
        f" steps; target <= {RESET_SHARE_TARGET:.0%}: {verdict})"
    )
    steps_per_s = 1.0 / statistics.median(steps)
    print(
        f"  env steps/s    {steps_per_s:8.0f}"
        f"   ({steps_per_s / env.config.decision_rate_hz:.0f}x real time)"
    )


if __name__ == "__main__":
    main()
