"""TD3 update speed on the CPU: this learner vs Stable-Baselines3's TD3 vs the matmul floor.

All three are measured in the same run, on the same batch size, hidden sizes, observation
and action sizes, and thread count, in short interleaved rounds. These machines are shared:
the best round of each (timeit's advice: other jobs only ever add time) is the headline
figure, the median is shown beside it.

* **flightcombat**: a batch drawn as the trainers draw it (``BatchSampler``: a uniform
  ``ReplayBuffer`` sample into one preallocated batch) + ``TD3Agent.update`` (and the update
  alone, on one fixed batch), eager
  (the default) and with ``[td3] compile = true`` (``torch.compile``; its 20-30 s of
  compilation happen before timing, as they do before training; ``--no-compile`` skips it);
* **SB3**: ``TD3.train(gradient_steps=N)``, which samples its own buffer and updates
  (``pip install stable-baselines3``; it is a benchmark peer, not a dependency);
* **floor**: the bare ``torch.mm`` products one TD3 update needs, forward and backward
  (target actor, 2 target critics, 2 critics forward and backward, and every
  ``policy_delay``-th update the actor forward, critic-1 forward, its input-gradient
  backward and the actor backward), with preallocated outputs and nothing else.

    .venv/bin/python benchmarks/td3_speed.py                 # 256x256 and 128x128
    .venv/bin/python benchmarks/td3_speed.py --sizes 256 --updates 300 --rounds 5
"""

from __future__ import annotations

import os

# As `flightcombat train` does: sleeping, not spinning, OpenMP workers (the cores are shared).
# To measure libgomp's default instead, set GOMP_SPINCOUNT=300000 (its default spin count) or
# OMP_WAIT_POLICY yourself; on a loaded 2-core machine spinning made every figure 2-3x worse.
if "GOMP_SPINCOUNT" not in os.environ:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from flightcombat.td3 import BatchSampler, ReplayBuffer, TD3Agent, TD3Config  # noqa: E402
from flightcombat.td3.trainer import default_torch_threads  # noqa: E402

#: Targets from issue 3: at least this many times SB3's rate, and within this factor of the floor.
TARGET_VS_SB3 = 1.5
TARGET_VS_FLOOR = 1.3


class _BoxEnv(gym.Env):
    """A do-nothing env that only carries the spaces SB3 needs to build its networks."""

    def __init__(self, obs_dim: int, act_dim: int) -> None:
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        return np.zeros(self.observation_space.shape, np.float32), 0.0, False, False, {}


def _fill(n: int, obs_dim: int, act_dim: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "obs": rng.standard_normal((n, obs_dim)).astype(np.float32),
        "next_obs": rng.standard_normal((n, obs_dim)).astype(np.float32),
        "actions": rng.uniform(-1, 1, (n, act_dim)).astype(np.float32),
        "rewards": rng.standard_normal(n).astype(np.float32),
        "dones": (rng.random(n) < 0.01).astype(np.float32),
    }


def _rate(fn: Callable[[int], None], n: int) -> float:
    """Updates per second of ``fn(n)`` (which performs ``n`` updates)."""
    start = time.perf_counter()
    fn(n)
    return n / (time.perf_counter() - start)


def make_ours(
    hidden: int, batch: int, obs_dim: int, act_dim: int, data: dict, compile: bool = False
) -> tuple[Callable, Callable]:
    cfg = TD3Config(hidden_sizes=(hidden, hidden), batch_size=batch, compile=compile)
    agent = TD3Agent(obs_dim, act_dim, -1.0, 1.0, cfg, seed=0)
    buf = ReplayBuffer(len(data["obs"]), obs_dim, act_dim, seed=0)
    buf.add(data["obs"], data["actions"], data["rewards"], data["next_obs"], data["dones"])
    fixed = buf.sample(batch)
    sample = BatchSampler(buf, batch)

    def sample_and_update(n: int) -> None:
        for _ in range(n):
            agent.update(sample())

    def update_only(n: int) -> None:
        for _ in range(n):
            agent.update(fixed)

    return sample_and_update, update_only


def make_sb3(hidden: int, batch: int, obs_dim: int, act_dim: int, data: dict) -> Callable | None:
    try:
        from stable_baselines3 import TD3
        from stable_baselines3.common.logger import configure
    except ImportError:
        return None
    n = len(data["obs"])
    model = TD3(
        "MlpPolicy",
        _BoxEnv(obs_dim, act_dim),
        buffer_size=n,
        batch_size=batch,
        learning_starts=0,
        policy_kwargs={"net_arch": [hidden, hidden]},
        device="cpu",
        seed=0,
    )
    model.set_logger(configure(None, []))
    rb = model.replay_buffer
    rb.observations[:, 0] = data["obs"]
    rb.next_observations[:, 0] = data["next_obs"]
    rb.actions[:, 0] = data["actions"]
    rb.rewards[:, 0] = data["rewards"]
    rb.dones[:, 0] = data["dones"]
    rb.full, rb.pos = True, 0

    def train(k: int) -> None:
        model.train(gradient_steps=k, batch_size=batch)

    return train


def make_floor(
    hidden: int, batch: int, obs_dim: int, act_dim: int, policy_delay: int = 2
) -> Callable:
    """The bare products of one update, forward and backward, as ``torch.mm`` with ``out=``."""
    B, h, o, a = batch, hidden, obs_dim, act_dim

    def mm(m: int, k: int, n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return torch.randn(m, k), torch.randn(k, n), torch.empty(m, n)

    def mlp_fwd(i: int, out: int) -> list:
        return [mm(B, i, h), mm(B, h, h), mm(B, h, out)]

    def mlp_bwd(i: int, out: int, need_input_grad: bool) -> list:
        ops = [
            mm(h, B, out),
            mm(B, out, h),  # last layer: dW, dX
            mm(h, B, h),
            mm(B, h, h),  # hidden layer: dW, dX
            mm(i, B, h),
        ]  # first layer: dW
        if need_input_grad:
            ops.append(mm(B, h, i))
        return ops

    critic_step = (
        mlp_fwd(o, a)  # target actor
        + 2 * mlp_fwd(o + a, 1)  # target critics
        + 2 * mlp_fwd(o + a, 1)  # critics
        + 2 * mlp_bwd(o + a, 1, need_input_grad=False)  # critics backward
    )
    actor_step = (
        mlp_fwd(o, a)
        + mlp_fwd(o + a, 1)  # actor, critic 1
        + [mm(B, 1, h), mm(B, h, h), mm(B, h, a)]  # critic 1 backward, input grads only
        + mlp_bwd(o, a, need_input_grad=False)  # actor backward
    )

    def run(n: int) -> None:
        for u in range(n):
            for x, w, out in critic_step:
                torch.mm(x, w, out=out)
            if u % policy_delay == 0:
                for x, w, out in actor_step:
                    torch.mm(x, w, out=out)

    return run


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--sizes", default="256,128", help="hidden widths (two layers each), comma-separated"
    )
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--obs-dim", type=int, default=17, help="17/6: a MuJoCo-sized problem")
    parser.add_argument("--act-dim", type=int, default=6)
    parser.add_argument("--updates", type=int, default=60, help="updates per timed round")
    parser.add_argument(
        "--rounds", type=int, default=15, help="interleaved rounds; best round and median shown"
    )
    parser.add_argument(
        "--threads", type=int, default=0, help="torch threads (0: as the trainer picks)"
    )
    parser.add_argument(
        "--no-compile", action="store_true", help="skip the torch.compile'd learner"
    )
    args = parser.parse_args()

    threads = args.threads or default_torch_threads()
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    print(
        f"torch {torch.__version__}, {threads} threads, {os.cpu_count()} CPUs, "
        f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY')}, "
        f"GOMP_SPINCOUNT={os.environ.get('GOMP_SPINCOUNT')}, load {os.getloadavg()[0]:.1f}, "
        f"batch {args.batch}, "
        f"obs {args.obs_dim}, act {args.act_dim}, {args.updates} updates x "
        f"{args.rounds} rounds"
    )
    data = _fill(50_000, args.obs_dim, args.act_dim)
    for hidden in (int(s) for s in args.sizes.split(",")):
        ours, ours_fixed = make_ours(hidden, args.batch, args.obs_dim, args.act_dim, data)
        sb3 = make_sb3(hidden, args.batch, args.obs_dim, args.act_dim, data)
        floor = make_floor(hidden, args.batch, args.obs_dim, args.act_dim)
        runners = {"ours": ours, "ours_update_only": ours_fixed, "floor": floor}
        if not args.no_compile:
            start = time.perf_counter()
            compiled, compiled_fixed = make_ours(
                hidden, args.batch, args.obs_dim, args.act_dim, data, compile=True
            )
            print(
                f"  (torch.compile of the {hidden}x{hidden} update: "
                f"{time.perf_counter() - start:.0f} s)"
            )
            runners.update(compiled=compiled, compiled_update_only=compiled_fixed)
        if sb3 is not None:
            runners["sb3"] = sb3
        for fn in runners.values():  # warm-up: allocator, MKL, Adam state
            fn(max(10, args.updates // 10))
        rates: dict[str, list[float]] = {k: [] for k in runners}
        for _ in range(args.rounds):
            for name, fn in runners.items():
                rates[name].append(_rate(fn, args.updates))
        med = {k: statistics.median(v) for k, v in rates.items()}
        best = {k: max(v) for k, v in rates.items()}
        print(f"\n{hidden}x{hidden}:   updates/s, best round (median of {args.rounds})")
        labels = {
            "ours": "flightcombat sample+update",
            "ours_update_only": "flightcombat update only",
            "compiled": "  compiled sample+update",
            "compiled_update_only": "  compiled update only",
            "sb3": "stable-baselines3 TD3",
            "floor": "matmul floor",
        }
        for key, label in labels.items():
            if key in best:
                print(
                    f"  {label:27s}{best[key]:8.1f} ({med[key]:6.1f})   {1e3 / best[key]:6.2f} ms"
                )
        if "sb3" not in best:
            print("  stable-baselines3 TD3      not installed (pip install stable-baselines3)")
        for name, fig in (("best", best), ("median", med)):
            for learner in ("ours", "compiled"):
                if learner not in fig:
                    continue
                parts = []
                if "sb3" in fig:
                    r = fig[learner] / fig["sb3"]
                    verdict = "met" if r >= TARGET_VS_SB3 else "MISSED"
                    parts.append(f"/SB3 {r:.2f}x ({verdict} >= {TARGET_VS_SB3})")
                r = fig["floor"] / fig[learner]
                verdict = "met" if r <= TARGET_VS_FLOOR else "MISSED"
                parts.append(f"time/floor {r:.2f}x ({verdict} <= {TARGET_VS_FLOOR})")
                only = fig["floor"] / fig[f"{learner}_update_only"]
                parts.append(f"update-only time/floor {only:.2f}x")
                tag = "eager" if learner == "ours" else "compiled"
                print(f"  ratios ({name}, {tag}): " + ", ".join(parts))


if __name__ == "__main__":
    main()
