"""Env steps per second of the rollout worker pool, 1 worker against N, in one run.

Workers act with a real (untrained) 256x256 actor plus exploration noise on the F-16 env, and
ship their chunks to this process, which only counts them (no learning, so the figure is the
acting throughput the learner can draw on). Report the machine's load beside it: on 2 cores,
2 workers can only scale if nothing else runs.

    python benchmarks/rollout_speed.py [--env flightcombat/F16Dogfight-v0] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import time

#: The issue's target for 2 workers against 1 on 2 cores.
SCALING_TARGET = 1.7


def measure(env_id: str, n_workers: int, seconds: float, warmup_s: float) -> float:
    import gymnasium as gym

    import flightcombat  # noqa: F401
    from flightcombat.td3.networks import Actor
    from flightcombat.td3.workers import LocalWorkerPool, Weights, WorkerSpec

    probe = gym.make(env_id)
    engagement = getattr(probe.unwrapped, "engagement", None)
    for f in engagement.fighters if engagement is not None else ():
        f.sim.trim_table.fill_envelope()  # on disk: the workers start with the whole table
    actor = Actor.from_spaces(probe.observation_space, probe.action_space, hidden_sizes=(256, 256))
    probe.close()
    spec = WorkerSpec(env_id, {}, 1, dict(actor.init_kwargs), seed=0, chunk_steps=50)
    pool = LocalWorkerPool(spec, n_workers)
    try:
        state = {k: v.numpy() for k, v in actor.state_dict().items()}
        pool.broadcast(Weights(1, state, None, 0.1, False))
        seen: set[int] = set()
        t0 = time.perf_counter()
        while len(seen) < n_workers or time.perf_counter() - t0 < warmup_s:
            seen |= {c.worker for c in pool.poll(1.0)}
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            steps += sum(c.steps for c in pool.poll(1.0))
        return steps / (time.perf_counter() - t0)
    finally:
        pool.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="flightcombat/F16Dogfight-v0")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--warmup", type=float, default=5.0)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    one = measure(args.env, 1, args.seconds, args.warmup)
    many = measure(args.env, args.workers, args.seconds, args.warmup)
    ratio = many / one
    print(
        f"{args.env}: rollout workers on {os.cpu_count()} cores, load average"
        f" {load0:.2f} before, {os.getloadavg()[0]:.2f} after"
    )
    print(f"  1 worker     {one:8.0f} env steps/s")
    print(f"  {args.workers} workers    {many:8.0f} env steps/s")
    verdict = "met" if ratio >= SCALING_TARGET else "MISSED"
    print(f"  scaling      {ratio:8.2f}x   (target >= {SCALING_TARGET}x at 2 workers: {verdict})")


if __name__ == "__main__":
    main()
