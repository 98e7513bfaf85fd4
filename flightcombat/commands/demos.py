"""``flightcombat demos``: the autopilot expert flies F16Dogfight-v0; its seat is recorded.

This command is the room above both: it builds the expert (the autopilot's pursuit expert,
or any opponent name) and the opponents by name, and hands them to
:func:`flightcombat.bc.demos.collect_demos`, which knows only the ``Opponent`` protocol.
The dataset format is documented in :mod:`flightcombat.bc.dataset`.
"""

from __future__ import annotations

import argparse

#: The expert recorded by default: the autopilot's full pursuit expert.
DEFAULT_EXPERT = "autopilot"
DEFAULT_OPPONENTS = "straight,level_turn"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demos", help="record expert demonstrations (the autopilot) into a .npz dataset",
        description="Fly the expert in F16Dogfight-v0 against the named opponents and write"
                    " its observations, clean actions, rewards and episode ends to one .npz"
                    " file (schema: flightcombat.bc.dataset).",
    )
    p.add_argument("--episodes", type=int, default=20, help="episodes to record (default 20)")
    p.add_argument("--out", help="output file, .npz (written atomically)")
    p.add_argument("--check", metavar="FILE",
                   help="validate an existing dataset and print its summary (records nothing)")
    p.add_argument("--opponents", default=DEFAULT_OPPONENTS,
                   help=f"comma-separated opponent names, flown in turn (default"
                        f" {DEFAULT_OPPONENTS}); e.g. straight,level_turn,climb,break_turn")
    p.add_argument("--expert", default=DEFAULT_EXPERT,
                   help=f"the pilot to record, an opponent name (default {DEFAULT_EXPERT})")
    p.add_argument("--noise", type=float, default=0.0, metavar="SIGMA",
                   help="std of Gaussian noise on the executed action; the clean action is"
                        " recorded (default 0)")
    p.add_argument("--clean-gun-zone", action="store_true",
                   help="no noise while the target is inside gun range and within 6 deg of the"
                        " nose (the expert's fine tracking is recorded as flown)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episodes and the noise")
    p.add_argument("--starts", default=None,
                   help="comma-separated start geometries to cycle (default: drawn by the env)")
    p.add_argument("--duration", type=float, default=None,
                   help="episode time limit in s (default: the env's, 180)")
    p.add_argument("--observation", default=None,
                   help="observation preset (default: the env's, egocentric)")
    p.add_argument("--env-config", metavar="FILE.toml",
                   help="fly the env of a training config's [env] table (its reward, decision"
                        " rate, ...), so TD3 can replay the recorded rewards; --duration and"
                        " --observation still override it")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from tqdm import tqdm

    from flightcombat.bc.dataset import save_demos
    from flightcombat.bc.demos import collect_demos
    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig

    if args.check:
        return check(args.check)
    if not args.out:
        raise ValueError("--out FILE is required (or --check FILE to validate a dataset)")
    if args.episodes < 1:
        raise ValueError(f"--episodes {args.episodes}: record at least one episode")
    out = Path(args.out)
    if out.suffix != ".npz":
        raise ValueError(f"--out {out}: the dataset file must end in .npz")
    env: dict = {}
    if args.env_config:
        from flightcombat.config import config_table, load_toml

        env = config_table(load_toml(args.env_config), "env", args.env_config)
    if args.duration is not None:
        env["max_duration_s"] = args.duration
    if args.observation is not None:
        env["observation"] = args.observation
    config = DogfightConfig.from_dict(env)
    names = [n.strip() for n in args.opponents.split(",") if n.strip()]
    if not names:
        raise ValueError("--opponents: name at least one opponent")
    opponents = {n: make_opponent(n, config) for n in names}
    expert = make_opponent(args.expert, config)
    starts = [s.strip() for s in args.starts.split(",")] if args.starts else None

    t0 = time.perf_counter()
    max_steps = config.max_steps * args.episodes
    bar = tqdm(total=max_steps, unit="step", desc="demos", disable=args.no_progress,
               dynamic_ncols=True)
    tally: dict[str, int] = {}

    def on_episode(ep) -> None:
        tally[ep.winner] = tally.get(ep.winner, 0) + 1
        # The bar counts steps; an episode that ends early jumps it to its episode's end.
        bar.update(config.max_steps * (ep.index + 1) - bar.n)
        bar.set_postfix({"vs": ep.opponent, "last": f"{ep.winner} ({ep.reason})"})

    try:
        dataset = collect_demos(expert, opponents, args.episodes, config=config, seed=args.seed,
                                noise_sigma=args.noise, clean_gun_zone=args.clean_gun_zone,
                                starts=starts, expert_name=args.expert,
                                on_step=lambda: bar.update(1), on_episode=on_episode)
    finally:
        bar.close()
    save_demos(out, dataset)
    wall_s = time.perf_counter() - t0
    wins = ", ".join(f"{k} {v}" for k, v in sorted(tally.items()))
    print(f"wrote {out}: {dataset.n_episodes} episodes, {dataset.n_transitions} transitions,"
          f" {out.stat().st_size / 1e6:.1f} MB in {wall_s:.1f} s (outcomes: {wins})")
    return 0


def check(path: str) -> int:
    """Validate a dataset file and print a summary; a bad file is a one-line error."""
    import collections

    from flightcombat.bc.dataset import load_demos

    ds = load_demos(path)
    meta = ds.metadata
    outcomes = collections.Counter(ds.episode_winners.tolist())
    print(f"{path}: {ds.n_episodes} episodes, {ds.n_transitions} transitions;"
          f" expert {meta.get('expert')}; opponents {', '.join(meta.get('opponents', []))};"
          f" observation {ds.observation_preset} ({len(ds.observation_fields)} fields);"
          f" noise {meta.get('noise_sigma')}; seed {meta.get('seed')};"
          f" outcomes {dict(sorted(outcomes.items()))}")
    return 0
