"""Vehicle-steps per second of the batched Dubins env against a loop over single envs.

Both run the obstacle world (DubinsObstacles-v0's default layout: four rectangles) with
8 LIDAR beams, random actions and autoreset, on one CPU core (the process is pinned to
one), in the same run. The batched env is the native ``DubinsVectorEnv`` with 1,024
vehicles; the loop steps ``--loop-envs`` single ``DubinsObstaclesEnv`` one after another,
resetting each when its episode ends. Prints the median over ``--repeats`` timings and the
ratio, and exits 1 if the batched env falls below 500,000 vehicle-steps/s or 50x the loop
(the issue's bars).

Two clocks: CPU time of this process (``time.process_time``: the seconds the one core
actually spent on it, which is what "per core" means, and steady when other jobs share the
machine) and wall-clock time (what you wait, lower whenever the core is shared). The bars
are checked on CPU time; both are printed.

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


def time_batched(n: int, steps: int, seed: int) -> tuple[float, float]:
    """(vehicle-steps per CPU second, per wall second) of the batched env."""
    env = DubinsVectorEnv(n, task="obstacles")
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    for a in actions[:10]:  # warm-up
        env.step(a)
    c0, t0 = time.process_time(), time.perf_counter()
    for a in actions:
        env.step(a)
    c1, t1 = time.process_time(), time.perf_counter()
    return n * steps / (c1 - c0), n * steps / (t1 - t0)


def time_loop(n_envs: int, steps: int, seed: int) -> tuple[float, float]:
    """(vehicle-steps per CPU second, per wall second) of single envs stepped in a loop."""
    envs = [DubinsObstaclesEnv() for _ in range(n_envs)]
    for i, e in enumerate(envs):
        e.reset(seed=seed + i)
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, n_envs, 2)).astype(np.float32)
    c0, t0 = time.process_time(), time.perf_counter()
    for a in actions:
        for e, ai in zip(envs, a, strict=True):
            _, _, term, trunc, _ = e.step(ai)
            if term or trunc:
                e.reset()
    c1, t1 = time.process_time(), time.perf_counter()
    return n_envs * steps / (c1 - c0), n_envs * steps / (t1 - t0)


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
    for k, clock in enumerate(("CPU time", "wall clock")):
        b = statistics.median(x[k] for x in batched)
        s = statistics.median(x[k] for x in loop)
        print(f"[{clock}] batched DubinsVectorEnv({args.vehicles}): {b:12,.0f} vehicle-steps/s"
              f"  (runs: {', '.join(f'{x[k]:,.0f}' for x in batched)})")
        print(f"[{clock}] loop over {args.loop_envs} single envs:  {s:12,.0f} vehicle-steps/s"
              f"  (runs: {', '.join(f'{x[k]:,.0f}' for x in loop)})")
        print(f"[{clock}] ratio batched / loop: {b / s:.1f}x")
        if k == 0:
            ok = b >= MIN_BATCHED_STEPS_PER_S and b / s >= MIN_RATIO
    print(f"{'PASS' if ok else 'FAIL'} (CPU time): need >= {MIN_BATCHED_STEPS_PER_S:,}"
          f" vehicle-steps/s and >= {MIN_RATIO:.0f}x the loop")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
