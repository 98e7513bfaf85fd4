"""Vehicle-steps per second of the batched Dubins env against a loop over single envs.

Both run the obstacle world (DubinsObstacles-v0's default layout: four rectangles) with
8 LIDAR beams, random actions and autoreset, on one CPU core (the process is pinned to
one), in the same run. The batched env is the native ``DubinsVectorEnv`` with 1,024
vehicles; the loop steps ``--loop-envs`` single ``DubinsObstaclesEnv`` one after another,
resetting each when its episode ends. Prints the median over ``--repeats`` timings and the
ratio, and exits 1 if the batched env falls below 500,000 vehicle-steps/s or 50x the loop
(the issue's bars).

    python benchmarks/dubins_speed.py [--vehicles 1024] [--steps 300] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

from flightcombat.dubins.envs import DubinsObstaclesEnv, DubinsVectorEnv

MIN_BATCHED_STEPS_PER_S = 500_000
MIN_RATIO = 50.0


def pin_to_one_core() -> str:
    try:
        core = sorted(os.sched_getaffinity(0))[-1]
        os.sched_setaffinity(0, {core})
        return f"pinned to CPU {core}"
    except (AttributeError, OSError):  # not Linux
        return "not pinned (no sched_setaffinity)"


def time_batched(n: int, steps: int, seed: int) -> float:
    env = DubinsVectorEnv(n, task="obstacles")
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    for a in actions[:10]:  # warm-up
        env.step(a)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return n * steps / (time.perf_counter() - t0)


def time_loop(n_envs: int, steps: int, seed: int) -> float:
    envs = [DubinsObstaclesEnv() for _ in range(n_envs)]
    for i, e in enumerate(envs):
        e.reset(seed=seed + i)
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, n_envs, 2)).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        for e, ai in zip(envs, a, strict=True):
            _, _, term, trunc, _ = e.step(ai)
            if term or trunc:
                e.reset()
    return n_envs * steps / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vehicles", type=int, default=1024)
    p.add_argument("--steps", type=int, default=300, help="batched steps per timing")
    p.add_argument("--loop-envs", type=int, default=16)
    p.add_argument("--loop-steps", type=int, default=200, help="steps of each single env")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    print(f"dubins_speed: {pin_to_one_core()}; obstacle layout, 8 beams, random actions")
    batched, loop = [], []
    for r in range(args.repeats):  # interleaved, so that load changes hit both alike
        batched.append(time_batched(args.vehicles, args.steps, args.seed + r))
        loop.append(time_loop(args.loop_envs, args.loop_steps, args.seed + r))
    b, s = statistics.median(batched), statistics.median(loop)
    ratio = b / s
    print(f"batched DubinsVectorEnv({args.vehicles}): {b:12,.0f} vehicle-steps/s"
          f"  (runs: {', '.join(f'{x:,.0f}' for x in batched)})")
    print(f"loop over {args.loop_envs} single envs: {s:12,.0f} vehicle-steps/s"
          f"  (runs: {', '.join(f'{x:,.0f}' for x in loop)})")
    print(f"ratio batched / loop: {ratio:.1f}x")
    ok = b >= MIN_BATCHED_STEPS_PER_S and ratio >= MIN_RATIO
    print(f"{'PASS' if ok else 'FAIL'}: need >= {MIN_BATCHED_STEPS_PER_S:,} vehicle-steps/s"
          f" and >= {MIN_RATIO:.0f}x the loop")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
