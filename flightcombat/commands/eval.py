"""``flightcombat eval TARGET``: evaluate a trained policy over a fixed, seeded set of starts.

TARGET is a run dir (its ``policy_best.pt``, else ``policy.pt``, with the env and env_kwargs
read from the run's ``config.toml``) or a policy file (env from ``--env`` or the policy's
metadata, env_kwargs from ``--env-kwargs``, the metadata, or a ``config.toml`` beside it).

The evaluation is chosen by env family (:data:`EVALUATORS`, keyed by env id):

* Dubins reach / obstacles: success rate, mean time to target, wall hits, mean return, in
  the env's own 1000-step episodes (a ``max_episode_steps`` the run trained with is dropped
  unless ``--env-kwargs`` sets it);
* Dubins dogfight: win / loss / draw rates against ``--opponent`` (default pure pursuit);
* F-16 dogfight: per opponent of ``--opponents`` a table of wins, losses, draws and crashes
  with 95% Wilson intervals, the mean time to kill and the wins decided by each minute
  (:func:`flightcombat.jsbsim_env.evaluation.evaluate_pilot`), from start geometries cycling
  offensive, neutral, defensive, head-on, in the standard 180 s engagements (a shorter
  ``max_duration_s`` the run trained with is dropped unless ``--env-kwargs`` sets it);
  ``--record DIR`` writes a rerun ``.rrd`` and a Tacview ``.acmi`` of the first engagement
  against each opponent.

``--policy MODEL`` is the same as the positional TARGET (a run dir or a policy file). Another
family plugs in by adding its env id and a function to :data:`EVALUATORS`. Starts are seeds
``10000 + 1000 * --seed + i`` for ``i < --episodes``, held out from training, so every
evaluation of every policy sees the same starts. ``--seed 0,1,2`` flies several such blocks
and pools them (the F-16 table then adds a line per block): one block of 100 fights moves
by several wins with the last bit of a float, three give a figure to hold a bar against.

    flightcombat eval --policy runs/f16_vs_bc/policy.pt \
        --opponents straight,level_turn,autopilot,policy:models/bc_opponent.pt \
        --episodes 100 --json eval.json --record replays/
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

#: Policy files looked for in a run dir, in order.
RUN_DIR_POLICIES = ("policy_best.pt", "policy.pt")
RUN_CONFIG_NAME = "config.toml"
F16_ENV_ID = "flightcombat/F16Dogfight-v0"
#: F-16 opponents evaluated when ``--opponents`` is not given.
DEFAULT_F16_OPPONENTS = "straight,level_turn,autopilot,policy:models/bc_opponent.pt"
#: The cycle of F-16 start geometries (episode i flies F16_STARTS[i % 4]).
F16_STARTS = ("offensive", "neutral", "defensive", "head_on")
#: First seed of the held-out starts (see the module doc).
EVAL_SEED_BASE = 10000
EVAL_SEED_BLOCK = 1000


def parse_blocks(text: str) -> tuple[int, ...]:
    """``--seed``: one block of starts (``0``) or several, comma-separated (``0,1,2``)."""
    parts = [t.strip() for t in str(text).split(",")]
    try:
        blocks = tuple(int(t) for t in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give a block number (0) or several, comma-separated (0,1,2)") from None
    if any(b < 0 for b in blocks):
        raise argparse.ArgumentTypeError(f"{text!r}: block numbers are >= 0")
    if len(set(blocks)) != len(blocks):
        raise argparse.ArgumentTypeError(f"{text!r} names a block twice")
    return blocks


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "eval", help="evaluate a trained policy over a fixed set of seeded starts",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("target", type=Path, metavar="TARGET", nargs="?",
                   help="a run dir or a policy file (or give --policy)")
    p.add_argument("--policy", type=Path, metavar="MODEL",
                   help="a policy file or run dir to evaluate (instead of TARGET)")
    p.add_argument("--env", help="env id (default: from the run's config or the policy)")
    p.add_argument("--env-kwargs", help="JSON object of env arguments (overrides the run's)")
    p.add_argument("--episodes", type=int, default=100, help="starts to evaluate (default 100)")
    p.add_argument("--seed", type=parse_blocks, default=(0,), metavar="N[,M,...]",
                   help="which block of starts (default 0), or several pooled (0,1,2)")
    p.add_argument("--opponent", default="pure_pursuit",
                   help="dogfight opponent: pure_pursuit (default), precise_pursuit, straight"
                        " or random")
    p.add_argument("--opponents", metavar="A,B,...",
                   help="F-16: comma-separated opponent names or policy:PATH (default"
                        f" {DEFAULT_F16_OPPONENTS})")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="F-16: fly the engagements in N processes (default: the CPUs this"
                        " process may use, at most 2); the figures do not depend on N")
    p.add_argument("--protection", choices=("auto", "on", "off"), default="auto",
                   help="F-16: fly the policy behind envelope protection (g limiter, ground"
                        " collision avoidance): auto (default) as its metadata says, on, off")
    p.add_argument("--base-only", action="store_true",
                   help="F-16: fly a residual or tactics policy's base pilot alone (its"
                        " correction or tactic held at 0, behind the same protection): the"
                        " baseline it is measured against")
    p.add_argument("--record", type=Path, metavar="DIR",
                   help="F-16: write a replay (.rrd and .acmi) of the first engagement against"
                        " each opponent into DIR")
    p.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    p.add_argument("--picture", type=Path, metavar="PNG",
                   help="also draw episodes of the first starts (arena, obstacles, LIDAR,"
                        " paths) to this PNG")
    p.set_defaults(func=run)


def _read_run_config(path: Path) -> tuple[str | None, dict[str, Any]]:
    """(env id, env_kwargs) from a run's ``config.toml``."""
    import tomllib

    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from exc
    env_id = doc.get("env_id")
    if doc.get("trainer") == "dubins_selfplay":
        env_id = "flightcombat/DubinsDogfight-v0"
    if doc.get("trainer") == "f16_td3":  # its [env] table is the DogfightConfig
        return F16_ENV_ID, dict(doc.get("env", {}))
    kwargs = doc.get("env_kwargs", {})
    if not isinstance(kwargs, dict):
        raise ValueError(f"{path}: env_kwargs must be a table")
    return env_id, dict(kwargs)


def resolve_target(target: Path, env: str | None, env_kwargs_json: str | None
                   ) -> tuple[Path, str, dict[str, Any], Any]:
    """(policy file, env id, env kwargs, loaded policy) for TARGET and the flags."""
    from flightcombat.td3 import load_policy

    run_env, run_kwargs = None, {}
    if target.is_dir():
        policy_path = next((target / n for n in RUN_DIR_POLICIES if (target / n).is_file()), None)
        if policy_path is None:
            raise FileNotFoundError(f"{target}: no {' or '.join(RUN_DIR_POLICIES)} in this run dir")
    elif target.is_file():
        policy_path = target
    else:
        raise FileNotFoundError(f"{target}: no such run dir or policy file")
    cfg = policy_path.parent / RUN_CONFIG_NAME
    if cfg.is_file():
        run_env, run_kwargs = _read_run_config(cfg)
    policy = load_policy(policy_path)
    meta = policy.metadata
    env_id = env or run_env or meta.get("env")
    if not env_id and "observation_preset" in meta:  # an F-16 policy (e.g. a clone)
        env_id = F16_ENV_ID
    if not env_id:
        raise ValueError(f"{policy_path}: cannot tell which env it was trained on; pass --env")
    kwargs = dict(meta.get("env_kwargs") or {})
    if env_id == F16_ENV_ID:  # the DogfightConfig the policy was trained in
        kwargs.update(meta.get("env_config") or {})
    kwargs.update(run_kwargs)
    if env_kwargs_json:
        try:
            extra = json.loads(env_kwargs_json)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--env-kwargs is not valid JSON ({exc})") from exc
        if not isinstance(extra, dict):
            raise ValueError("--env-kwargs must be a JSON object, e.g. '{\"reward_scale\": 1}'")
        kwargs.update(extra)
    return policy_path, env_id, kwargs, policy


def _dubins_seeds(args: argparse.Namespace) -> list[int]:
    """The starts of every block ``--seed`` names, block after block."""
    from flightcombat.dubins.evaluation import eval_seeds

    return [s for b in args.seed for s in eval_seeds(args.episodes, b)]


def _eval_dubins_reach(args: argparse.Namespace, policy: Any, env_id: str,
                       env_kwargs: Mapping[str, Any]) -> Any:
    from flightcombat.dubins.evaluation import evaluate_reach

    task = "obstacles" if env_id == "flightcombat/DubinsObstacles-v0" else "reach"
    kwargs = dict(env_kwargs)
    if "max_episode_steps" not in _user_kwargs(args):
        kwargs.pop("max_episode_steps", None)  # the study's episodes, whatever training used
    seeds = _dubins_seeds(args)
    if args.picture:
        from flightcombat.dubins.evaluation import fly_reach_episode
        from flightcombat.dubins.render import save_reach_pictures

        eps = [fly_reach_episode(policy, task, kwargs, s) for s in seeds[:2]]
        save_reach_pictures(eps, args.picture, f"{env_id}: {policy_label(args)}")
    return evaluate_reach(policy, task, kwargs, seeds, env_id)


def policy_label(args: argparse.Namespace) -> str:
    return str(args.target)


def _user_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return json.loads(args.env_kwargs) if args.env_kwargs else {}


def _eval_dubins_dogfight(args: argparse.Namespace, policy: Any, env_id: str,
                          env_kwargs: Mapping[str, Any]) -> Any:
    from flightcombat.dubins.evaluation import evaluate_dogfight

    kwargs = dict(env_kwargs)
    kwargs.pop("opponent", None)  # the single-agent env's opponent: --opponent decides here
    seeds = _dubins_seeds(args)
    if args.picture:
        from flightcombat.dubins.evaluation import dogfight_picture

        dogfight_picture(policy, args.opponent, kwargs, seeds, args.picture)
    return evaluate_dogfight(policy, args.opponent, kwargs, seeds, env_id)


class F16Report:
    """The F-16 evaluation: the per-opponent table, its settings and how long it took."""

    def __init__(self, report: Any, starts: tuple[str, ...], seeds: dict[int, int],
                 wall_s: float, recordings: dict[str, list[str]],
                 protection: dict[str, Any] | None = None,
                 residual: dict[str, Any] | None = None, base_only: bool = False,
                 layer: str | None = None) -> None:
        self.report, self.starts = report, starts
        #: block -> the first seed of its starts (``--seed``), in the order flown.
        self.seeds = seeds
        self.wall_s, self.recordings = wall_s, recordings
        #: The envelope protection the pilot flew behind (its settings), or None.
        self.protection = protection
        #: The settings of the layer (residual or tactics) the policy flew on its base pilot,
        #: or None.
        self.residual = residual
        #: Whether the residual policy's correction was held at 0 (``--base-only``).
        self.base_only = base_only
        #: What the policy flew on its base (the layer's ``describe()``), or None.
        self.layer = layer

    def lines(self) -> list[str]:
        from flightcombat.dubins.evaluation import seed_ranges

        n = sum(r.episodes for r in self.report.rows)
        out = self.report.table().splitlines()
        if len(self.seeds) > 1:
            out.append("per block (W-L-D (crashes)):")
            for block, rows in self.block_rows().items():
                out.append(f"  --seed {block}: " + "; ".join(
                    f"{r.opponent} {r.wins}-{r.losses}-{r.draws} ({r.crashes})" for r in rows))
        seeds = sorted({e.seed for e in self.report.episodes})
        out.append(f"{n} engagements from seeds {seed_ranges(seeds)}, starts cycling"
                   f" {', '.join(self.starts)}; {self.wall_s:.1f} s wall-clock")
        if self.protection is not None:
            on = [k for k in ("ground", "g_limit", "low_speed") if self.protection.get(k)]
            out.append(f"the pilot flew behind envelope protection ({', '.join(on) or 'none'})")
        if self.residual is not None and self.base_only:
            out.append(f"the {self.residual['base']!r} pilot flew alone: the policy's"
                       " layer on it was held at 0 (--base-only)")
        elif self.residual is not None:
            out.append(f"the policy flew {self.layer}")
        for name, files in self.recordings.items():
            out.append(f"replay of the first engagement vs {name}: {', '.join(files)}")
        return out

    def block_rows(self) -> dict[int, list[Any]]:
        """The table of each block alone (block -> its rows, one per opponent)."""
        from flightcombat.jsbsim_env.evaluation import _tabulate

        if len(self.seeds) == 1:
            return {block: self.report.rows for block in self.seeds}
        names = [r.opponent for r in self.report.rows]
        episodes = self.report.episodes
        return {block: _tabulate([e for e in episodes if first <= e.seed < first
                                  + EVAL_SEED_BLOCK], names)
                for block, first in self.seeds.items()}

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        first = next(iter(self.seeds.values()))
        blocks = [{"block": b, "seed": self.seeds[b], "rows": [asdict(r) for r in rows]}
                  for b, rows in self.block_rows().items()]
        return {**self.report.to_dict(), "starts": list(self.starts), "seed": first,
                "blocks": blocks,
                "wall_s": self.wall_s, "recordings": self.recordings,
                "protection": self.protection, "residual": self.residual,
                "layer": self.layer, "base_only": self.base_only}


def _safe_name(name: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "opponent"


#: Engagements per task handed to a worker process (small enough to keep 2 workers even).
F16_CHUNK = 5


PROTECTION_CHOICES: dict[str, bool | str] = {"auto": "auto", "on": True, "off": False}


def _f16_chunk(task: tuple[str, str, dict[str, Any], int, int, int, str, bool]) -> list[Any]:
    """Episodes [first, stop) of one opponent, numbered as in a single-process evaluation.

    Runs in a worker process: the JSBSim executives are built here (they cannot be pickled).
    Episode i flies seed ``seed + i`` and start ``F16_STARTS[i % 4]``, exactly as
    ``evaluate_pilot`` numbers them in one call.
    """
    import torch

    from flightcombat.bc.policy_opponent import PolicyOpponent
    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig
    from flightcombat.jsbsim_env.evaluation import evaluate_pilot

    torch.set_num_threads(1)
    policy_path, name, kwargs, seed, first, stop, protection, base_only = task
    config = DogfightConfig.from_dict(kwargs)
    k = first % len(F16_STARTS)
    starts = F16_STARTS[k:] + F16_STARTS[:k]
    pilot = PolicyOpponent(policy_path, config, PROTECTION_CHOICES[protection], base_only)
    part = evaluate_pilot(pilot, {name: make_opponent(name, config)},
                          stop - first, seed=seed + first, starts=starts, config=config)
    for r in part.episodes:
        r.episode += first
    return part.episodes


def _default_jobs() -> int:
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        n = os.cpu_count() or 1
    return max(1, min(n, 2))


def _eval_f16(args: argparse.Namespace, policy: Any, env_id: str,
              env_kwargs: Mapping[str, Any]) -> F16Report:
    import time

    from tqdm import tqdm

    from flightcombat.bc.policy_opponent import PolicyOpponent
    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig
    from flightcombat.jsbsim_env.evaluation import EvaluationReport, _tabulate

    kwargs = dict(env_kwargs)
    kwargs.pop("opponent", None)  # --opponents decides here
    if "max_duration_s" not in _user_kwargs(args):
        kwargs.pop("max_duration_s", None)  # the standard engagement, whatever training used
    config = DogfightConfig.from_dict(kwargs)
    names = [n.strip() for n in (args.opponents or DEFAULT_F16_OPPONENTS).split(",")]
    names = [n for n in names if n]
    if not names:
        raise ValueError("--opponents: name at least one opponent")
    if len(set(names)) != len(names):
        raise ValueError(f"--opponents names an opponent twice: {args.opponents}")
    opponents = {n: make_opponent(n, config) for n in names}
    protection = getattr(args, "protection", "auto")
    base_only = bool(getattr(args, "base_only", False))
    pilot = PolicyOpponent(args.policy_path, config, PROTECTION_CHOICES[protection], base_only)
    seeds = {b: EVAL_SEED_BASE + EVAL_SEED_BLOCK * b for b in args.seed}
    seed = seeds[args.seed[0]]
    jobs = args.jobs if args.jobs is not None else _default_jobs()
    if jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {jobs}")
    tasks = [(str(args.policy_path), n, kwargs, first, k, min(k + F16_CHUNK, args.episodes),
              protection, base_only) for first in seeds.values() for n in names
             for k in range(0, args.episodes, F16_CHUNK)]
    bar = tqdm(total=args.episodes * len(names) * len(seeds), unit="fight", desc="eval",
               disable=None)
    t0 = time.perf_counter()
    records: list[Any] = []
    try:
        if jobs == 1:
            for task in tasks:
                records += _f16_chunk(task)
                bar.update(task[5] - task[4])
        else:
            import multiprocessing as mp

            # fork: the workers inherit the imported modules; each builds its own executives.
            with mp.get_context("fork").Pool(min(jobs, len(tasks))) as pool:
                for part in pool.imap_unordered(_f16_chunk, tasks):
                    records += part
                    bar.update(len(part))
    finally:
        bar.close()
    wall_s = time.perf_counter() - t0
    order = {n: i for i, n in enumerate(names)}
    records.sort(key=lambda r: (order[r.opponent], r.seed))
    report = EvaluationReport(str(args.policy_path), _tabulate(records, names), records)
    recordings: dict[str, list[str]] = {}
    if args.record:
        from flightcombat.replay import record_episode

        args.record.mkdir(parents=True, exist_ok=True)
        for i, (name, opponent) in enumerate(opponents.items()):
            stem = args.record / f"{i:02d}_{_safe_name(name)}"
            rrd, acmi = stem.with_suffix(".rrd"), stem.with_suffix(".acmi")
            # Flies episode 0 again (same seed and start, deterministic pilots): the replay
            # is the engagement the table's first row of this opponent counts.
            result, _ = record_episode(pilot, opponent, config, seed=seed, start=F16_STARTS[0],
                                       rrd=rrd, acmi=acmi, pilots=(str(args.policy_path), name))
            first = next(r for r in report.episodes if r.opponent == name and r.seed == seed)
            if (result.reason, round(result.duration_s, 6)) != (first.reason,
                                                               round(first.duration_s, 6)):
                raise RuntimeError(
                    f"the recorded engagement vs {name} ({result.reason} at"
                    f" {result.duration_s:.1f} s) differs from the evaluated one"
                    f" ({first.reason} at {first.duration_s:.1f} s): a pilot is not"
                    " deterministic under its seed")
            recordings[name] = [str(rrd), str(acmi)]
    envelope = pilot.envelope
    residual = pilot.residual
    return F16Report(report, F16_STARTS, seeds, wall_s, recordings,
                     None if envelope is None else envelope.protection.to_dict(),
                     None if residual is None else residual.settings.to_dict(), base_only,
                     None if residual is None else residual.describe())


#: env id -> evaluator(args, policy, env_id, env_kwargs) returning a report with
#: ``lines()`` and ``to_dict()``.
EVALUATORS: dict[str, Callable[..., Any]] = {
    "flightcombat/DubinsReach-v0": _eval_dubins_reach,
    "flightcombat/DubinsObstacles-v0": _eval_dubins_reach,
    "flightcombat/DubinsDogfight-v0": _eval_dubins_dogfight,
    F16_ENV_ID: _eval_f16,
}


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if len(args.seed) > 1 and args.episodes > EVAL_SEED_BLOCK:
        # Block b's starts are seeds 10000 + 1000 b + i: more would fly the next block's.
        raise ValueError(f"--episodes {args.episodes} with several blocks (--seed"
                         f" {','.join(map(str, args.seed))}): a block holds {EVAL_SEED_BLOCK}"
                         " starts; pool more blocks instead")
    import torch

    # One thread: a batch of at most a few hundred observations through a small MLP gains
    # nothing from more, and on shared cores a second thread made each call ~20x slower.
    torch.set_num_threads(1)
    if (args.target is None) == (args.policy is None):
        raise ValueError("give the policy to evaluate as TARGET or as --policy MODEL (one of them)")
    args.target = args.target or args.policy
    policy_path, env_id, kwargs, policy = resolve_target(args.target, args.env, args.env_kwargs)
    args.policy_path = policy_path
    f16_only = args.opponents or args.record or getattr(args, "base_only", False)
    if env_id != F16_ENV_ID and f16_only:
        raise ValueError(f"--opponents, --record and --base-only are for the F-16 dogfight;"
                         f" {policy_path} is for {env_id}")
    evaluator = EVALUATORS.get(env_id)
    if evaluator is None:
        raise ValueError(f"no evaluation for env {env_id!r} yet; known:"
                         f" {', '.join(sorted(EVALUATORS))}")
    report = evaluator(args, policy, env_id, kwargs)
    print(f"policy {policy_path}")
    for line in report.lines():
        print(line)
    if args.json:
        data = {"policy": str(policy_path), "env_kwargs": kwargs, **report.to_dict()}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=args.json.parent, suffix=".json.tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600
        os.replace(tmp, args.json)
    return 0
