"""``flightcombat train --config FILE.toml``: train a policy from a TOML config.

The config's top-level ``trainer`` key picks the trainer (default ``"td3"``); each trainer
declares the top-level keys it reads, and anything else is an error naming the key. To add a
trainer, write a ``_run_<name>(doc, args)`` function and add it to :data:`TRAINERS` with its
keys.

TD3 config (see ``configs/pendulum_td3.toml``)::

    trainer = "td3"
    env_id = "Pendulum-v1"        # any registered Gymnasium id ("module:id" imports module)
    [env_kwargs]                  # passed to gymnasium.make
    [td3]                         # flightcombat.td3.TD3Config
    [train]                       # flightcombat.td3.TrainConfig
    [workers]                     # optional: flightcombat.td3.distributed.WorkersConfig
                                  # (workers = N acts in N processes; --workers N, --ray)

F-16 dogfight config (``trainer = "f16_td3"``, see ``configs/f16_vs_bc.toml`` and
``flightcombat.f16_td3``): tables ``[env]``, ``[init]``, ``[demos]``, ``[curriculum]``,
``[protection]`` (optional: envelope protection for the learner), ``[residual]`` (optional:
the learner flies corrections on a scripted pilot's sticks), ``[tactics]`` (optional, instead:
it sets a pursuit pilot's tactic offsets), ``[td3]``, ``[train]``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from flightcombat.config import check_top_level_keys, config_table

#: Name of the copy of the config kept in each run dir (what --resume reads back).
RUN_CONFIG_NAME = "config.toml"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a policy (TD3 by default) from a TOML config",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--config", type=Path, help="TOML config; optional with --resume (the run's copy is used)"
    )
    p.add_argument(
        "--resume",
        type=Path,
        metavar="RUN_DIR",
        help="continue the run in RUN_DIR from its last checkpoint",
    )
    p.add_argument(
        "--run-dir", type=Path, help="where the run is written (default: runs/<config name>)"
    )
    p.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N (default: cpu)")
    p.add_argument("--seed", type=int, help="overrides [train] seed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="act in N parallel rollout workers while the learner learns (overrides [workers])",
    )
    p.add_argument("--ray", action="store_true", help="run the workers as Ray actors (local Ray)")
    p.add_argument(
        "--ray-address",
        metavar="ADDRESS",
        help="run the workers on this Ray cluster (ray start --head prints it); implies --ray",
    )
    p.set_defaults(func=run)


def load_toml(path: Path) -> dict[str, Any]:
    import tomllib

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such config file")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from exc


def _run_td3(
    doc: dict[str, Any], args: argparse.Namespace, source: Path, run_dir: Path, resume: bool
) -> int:
    from flightcombat.td3 import TD3Config, TrainConfig, train

    env_id = doc.get("env_id")
    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"{source}: env_id (a registered Gymnasium id) is required")
    td3_cfg = TD3Config.from_dict(config_table(doc, "td3", source))
    train_table = config_table(doc, "train", source)
    if args.seed is not None:
        train_table["seed"] = args.seed
    if args.no_progress:
        train_table["progress"] = False
    train_cfg = TrainConfig.from_dict(train_table)

    import gymnasium as gym

    import flightcombat  # noqa: F401  (registers the package's envs)

    try:
        gym.spec(env_id)
    except gym.error.Error as exc:
        raise ValueError(
            f"{source}: env_id {env_id!r} is not a registered Gymnasium env ({exc})"
        ) from exc
    workers_table = config_table(doc, "workers", source)
    if args.workers is not None:
        workers_table["workers"] = args.workers
    if args.ray or args.ray_address:
        workers_table["backend"] = "ray"
    if args.ray_address:
        workers_table["ray_address"] = args.ray_address
    if workers_table.get("workers", 0):
        from flightcombat.td3.distributed import WorkersConfig, train_distributed

        result = train_distributed(
            env_id,
            td3_cfg,
            run_dir,
            resume=resume,
            workers=WorkersConfig.from_dict(workers_table),
            train_config=train_cfg,
            device=args.device,
            env_kwargs=config_table(doc, "env_kwargs", source),
        )
    else:
        result = train(
            env_id,
            td3_cfg,
            run_dir,
            resume=resume,
            train_config=train_cfg,
            device=args.device,
            env_kwargs=config_table(doc, "env_kwargs", source),
            env_name=env_id,
        )
    val = "n/a" if result.validation_reward is None else f"{result.validation_reward:.1f}"
    succ = (
        ""
        if result.validation_success_rate is None
        else f", success {result.validation_success_rate:.0%}"
    )
    print(
        f"{env_id}: {result.steps} steps, {result.episodes} episodes, {result.updates} updates; "
        f"validation return {val}{succ}; policy {result.policy_path}"
    )
    return 0


def _run_dubins_selfplay(
    doc: dict[str, Any], args: argparse.Namespace, source: Path, run_dir: Path, resume: bool
) -> int:
    from flightcombat.dubins.selfplay import run_from_config

    return run_from_config(doc, args, source, run_dir, resume)


def _run_f16_td3(
    doc: dict[str, Any], args: argparse.Namespace, source: Path, run_dir: Path, resume: bool
) -> int:
    from flightcombat.f16_td3 import setup_from_doc, train_f16

    if args.workers or args.ray or args.ray_address:
        raise ValueError("trainer 'f16_td3' runs in one process: drop --workers / --ray")
    overrides: dict[str, Any] = {}
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.no_progress:
        overrides["progress"] = False
    setup = setup_from_doc(doc, overrides)
    result = train_f16(setup, run_dir, resume=resume, device=args.device)
    win = (
        "n/a"
        if result.validation_success_rate is None
        else f"{result.validation_success_rate:.0%}"
    )
    print(
        f"f16_td3: {result.steps} steps, {result.episodes} episodes, {result.updates} updates;"
        f" last validation win rate {win}; policy {result.policy_path}"
    )
    return 0


#: trainer name -> (function, top-level keys it reads besides "trainer").
TRAINERS: dict[str, tuple[Callable[..., int], frozenset[str]]] = {
    "td3": (_run_td3, frozenset({"env_id", "env_kwargs", "td3", "train", "workers"})),
    "dubins_selfplay": (_run_dubins_selfplay, frozenset({"env_kwargs", "td3", "selfplay"})),
    # F-16 dogfight with init policy, demos and opponent curriculum (flightcombat.f16_td3).
    "f16_td3": (
        _run_f16_td3,
        frozenset({"env", "init", "demos", "curriculum", "protection", "residual", "tactics",
                   "td3", "train"}),
    ),
}


#: libgomp (torch's OpenMP) spins between parallel regions by default; on these shared 2-core
#: machines spinning workers steal the cores the work needs, and a 256x256 TD3 update went from
#: ~9 ms to 180-340 ms at load 6 (PASSIVE: 8-10 ms). It only takes effect before torch loads.
OMP_WAIT_POLICY = "PASSIVE"


def run(args: argparse.Namespace) -> int:
    if "torch" not in sys.modules:
        import os

        os.environ.setdefault("OMP_WAIT_POLICY", OMP_WAIT_POLICY)
    if args.config is None and args.resume is None:
        raise ValueError("give --config FILE.toml, or --resume RUN_DIR")
    if args.resume is not None and args.run_dir is not None and args.run_dir != args.resume:
        raise ValueError("--resume RUN_DIR already names the run dir; drop --run-dir")
    if args.resume is not None:
        run_dir = args.resume
        if not run_dir.is_dir():
            raise FileNotFoundError(f"{run_dir}: no such run dir to resume")
        source = args.config or run_dir / RUN_CONFIG_NAME
    else:
        source = args.config
        run_dir = args.run_dir or Path("runs") / source.stem
    doc = load_toml(source)
    trainer = doc.get("trainer", "td3")
    if trainer not in TRAINERS:
        raise ValueError(
            f"{source}: unknown trainer {trainer!r}; available: {', '.join(sorted(TRAINERS))}"
        )
    fn, keys = TRAINERS[trainer]
    check_top_level_keys(doc, keys, trainer, source)
    if args.resume is None:
        if (run_dir / "checkpoint.pt").exists():
            raise ValueError(
                f"{run_dir} already holds a run; use --resume {run_dir} or another --run-dir"
            )
        run_dir.mkdir(parents=True, exist_ok=True)
        if source.resolve() != (run_dir / RUN_CONFIG_NAME).resolve():
            shutil.copyfile(source, run_dir / RUN_CONFIG_NAME)
    print(f"{'resuming' if args.resume else 'training'} {trainer} in {run_dir}", file=sys.stderr)
    return fn(doc, args, source, run_dir, args.resume is not None)
