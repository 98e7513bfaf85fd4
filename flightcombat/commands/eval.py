"""``flightcombat eval TARGET``: evaluate a trained policy over a fixed, seeded set of starts.

TARGET is a run dir (its ``policy_best.pt``, else ``policy.pt``, with the env and env_kwargs
read from the run's ``config.toml``) or a policy file (env from ``--env`` or the policy's
metadata, env_kwargs from ``--env-kwargs``, the metadata, or a ``config.toml`` beside it).

The evaluation is chosen by env family (:data:`EVALUATORS`, keyed by env id):

* Dubins reach / obstacles: success rate, mean time to target, wall hits, mean return, in
  the env's own 1000-step episodes (a ``max_episode_steps`` the run trained with is dropped
  unless ``--env-kwargs`` sets it);
* Dubins dogfight: win / loss / draw rates against ``--opponent`` (default pure pursuit).

Another family (the F-16 dogfight) plugs in by adding its env id and a function to
:data:`EVALUATORS`. Starts are seeds ``10000 + 1000 * --seed + i`` for ``i < --episodes``,
held out from training, so every evaluation of every policy sees the same starts.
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


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "eval", help="evaluate a trained policy over a fixed set of seeded starts",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("target", type=Path, metavar="TARGET", help="a run dir or a policy file")
    p.add_argument("--env", help="env id (default: from the run's config or the policy)")
    p.add_argument("--env-kwargs", help="JSON object of env arguments (overrides the run's)")
    p.add_argument("--episodes", type=int, default=100, help="starts to evaluate (default 100)")
    p.add_argument("--seed", type=int, default=0, help="which block of starts (default 0)")
    p.add_argument("--opponent", default="pure_pursuit",
                   help="dogfight opponent: pure_pursuit (default), precise_pursuit, straight"
                        " or random")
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
    if not env_id:
        raise ValueError(f"{policy_path}: cannot tell which env it was trained on; pass --env")
    kwargs = dict(meta.get("env_kwargs") or {})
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


def _eval_dubins_reach(args: argparse.Namespace, policy: Any, env_id: str,
                       env_kwargs: Mapping[str, Any]) -> Any:
    from flightcombat.dubins.evaluation import eval_seeds, evaluate_reach

    task = "obstacles" if env_id == "flightcombat/DubinsObstacles-v0" else "reach"
    kwargs = dict(env_kwargs)
    if "max_episode_steps" not in _user_kwargs(args):
        kwargs.pop("max_episode_steps", None)  # the study's episodes, whatever training used
    seeds = eval_seeds(args.episodes, args.seed)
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
    from flightcombat.dubins.evaluation import eval_seeds, evaluate_dogfight

    kwargs = dict(env_kwargs)
    kwargs.pop("opponent", None)  # the single-agent env's opponent: --opponent decides here
    seeds = eval_seeds(args.episodes, args.seed)
    if args.picture:
        from flightcombat.dubins.evaluation import dogfight_picture

        dogfight_picture(policy, args.opponent, kwargs, seeds, args.picture)
    return evaluate_dogfight(policy, args.opponent, kwargs, seeds, env_id)


#: env id -> evaluator(args, policy, env_id, env_kwargs) returning a report with
#: ``lines()`` and ``to_dict()``.
EVALUATORS: dict[str, Callable[..., Any]] = {
    "flightcombat/DubinsReach-v0": _eval_dubins_reach,
    "flightcombat/DubinsObstacles-v0": _eval_dubins_reach,
    "flightcombat/DubinsDogfight-v0": _eval_dubins_dogfight,
}


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    import torch

    # One thread: a batch of at most a few hundred observations through a small MLP gains
    # nothing from more, and on shared cores a second thread made each call ~20x slower.
    torch.set_num_threads(1)
    policy_path, env_id, kwargs, policy = resolve_target(args.target, args.env, args.env_kwargs)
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
