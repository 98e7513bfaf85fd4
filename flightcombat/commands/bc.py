"""``flightcombat bc``: clone the autopilot from demonstrations (BC, optionally DAgger).

This is the room above ``bc`` and the autopilot: it hands the autopilot pilot that flew the
demonstrations (their metadata's ``expert``: ``autopilot``, or e.g. ``ace``) to DAgger as the
expert that labels the states the clone visits (bc itself never imports the autopilot).
It writes the model (a TD3-actor policy file whose metadata names the observation preset and
fields, so it plugs into the env as ``policy:PATH``) and a model card beside it
(``MODEL.card.json``): dataset hash, split, epochs, validation loss, the closed-loop table of
the clone and of the expert side by side, seed, package version and the command.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

#: The expert the clone learns from (and that labels DAgger's states) when the demos do not
#: name the one that flew them.
EXPERT = "autopilot"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "bc",
        help="behavioural cloning (and DAgger) of the expert of the demonstrations (the autopilot)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--demos", type=Path, required=True, help="demonstrations (.npz from flightcombat demos)"
    )
    p.add_argument("--out", type=Path, required=True, help="the model file to write (.pt)")
    p.add_argument(
        "--dagger-rounds", type=int, default=0, help="DAgger rounds after BC (default 0)"
    )
    p.add_argument("--dagger-episodes", type=int, default=10, help="episodes per DAgger round")
    p.add_argument(
        "--dagger-beta0", type=float, default=0.5,
        help="share of steps the expert flies in DAgger round 1 (halved each round; default 0.5)",
    )
    p.add_argument(
        "--dagger-warm-start",
        action="store_true",
        help="DAgger: each round fine-tunes the last clone instead of fitting from scratch",
    )
    p.add_argument(
        "--no-expert-sync",
        action="store_true",
        help="DAgger: the expert labels as a pure shadow, never re-synced to the clone's"
        " flight (the old behaviour, for comparison)",
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        default=20,
        help="closed-loop episodes per opponent for the model card (0: none)",
    )
    p.add_argument(
        "--eval-opponents",
        default="straight,level_turn",
        help="comma-separated opponents for the closed-loop table",
    )
    p.add_argument(
        "--no-expert-eval",
        action="store_true",
        help="skip the expert's side of the closed-loop table (it does not change)",
    )
    p.add_argument("--hidden", default="256,256", help="hidden layer widths (default 256,256)")
    p.add_argument("--epochs", type=int, default=200, help="most epochs (early stopping)")
    p.add_argument(
        "--gun-zone-weight",
        type=float,
        default=1.0,
        help="loss weight of states inside gun range and near the boresight (default 1:"
        " unweighted; needs the extended observation)",
    )
    p.add_argument(
        "--gun-zone-angle-deg",
        type=float,
        default=None,
        help="the gun zone's angle off the nose (default 6: the autopilot's fine tracking)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import hashlib
    import json
    import os
    import time

    from tqdm.auto import tqdm

    import flightcombat
    from flightcombat.bc.dagger import ClonePilot, DaggerConfig, clone_policy, dagger
    from flightcombat.bc.dataset import load_demos
    from flightcombat.bc.trainer import (
        GUN_ZONE_MAX_ANGLE_DEG,
        BCConfig,
        gun_zone_weights,
        train_bc,
    )
    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig
    from flightcombat.jsbsim_env.evaluation import evaluate_pilot
    from flightcombat.jsbsim_env.observations import get_preset, observation_metadata
    from flightcombat.td3.networks import save_policy

    t0 = time.perf_counter()
    demos = load_demos(args.demos)
    # DAgger's labels must come from the pilot the demonstrations are of.
    expert_name = demos.metadata.get("expert") or EXPERT
    env_config_dict = demos.metadata.get("env_config") or {}
    env_config = DogfightConfig.from_dict(env_config_dict) if env_config_dict else DogfightConfig()
    preset = env_config.observation
    demos.check_compatible(preset, [f.name for f in get_preset(preset)])
    hidden = tuple(int(h) for h in args.hidden.split(","))
    bc_cfg = BCConfig(hidden_sizes=hidden, max_epochs=args.epochs, seed=args.seed,
                      gun_zone_weight=args.gun_zone_weight)
    fields = list(demos.observation_fields)
    zone_angle_deg = (GUN_ZONE_MAX_ANGLE_DEG if args.gun_zone_angle_deg is None
                      else args.gun_zone_angle_deg)
    if not 0.0 < zone_angle_deg <= 180.0:
        raise ValueError(f"--gun-zone-angle-deg {zone_angle_deg}: need (0, 180] degrees")
    weight_fn = None
    if bc_cfg.gun_zone_weight != 1.0:
        def weight_fn(o):
            return gun_zone_weights(o, fields, bc_cfg.gun_zone_weight,
                                    max_angle_deg=zone_angle_deg)
        weight_fn(demos.observations[:1])  # a preset without the fields fails here, at once
    print(
        f"{args.demos}: {demos.n_transitions} transitions, {demos.n_episodes} episodes,"
        f" preset {preset!r}"
    )

    bar = tqdm(total=bc_cfg.max_epochs, desc="bc", unit="epoch", dynamic_ncols=True)

    def on_epoch(epoch: int, train_loss: float, val_loss: float) -> None:
        bar.update(1)
        bar.set_postfix(train=f"{train_loss:.4f}", val=f"{val_loss:.4f}")

    rounds: list[dict] = []
    if args.dagger_rounds > 0:
        opponents = {
            n: make_opponent(n, env_config)
            for n in dict.fromkeys(demos.metadata.get("opponents") or ["straight"])
        }
        result = dagger(
            demos.observations,
            demos.actions,
            demos.episode_ids,
            make_opponent(expert_name, env_config),
            opponents,
            env_config=env_config,
            bc_config=bc_cfg,
            config=DaggerConfig(
                rounds=args.dagger_rounds,
                episodes_per_round=args.dagger_episodes,
                beta0=args.dagger_beta0,
                sync_expert=not args.no_expert_sync,
                warm_start=args.dagger_warm_start,
                seed=10_000 + args.seed,
            ),
            progress=lambda msg: tqdm.write(msg),
            sample_weight_fn=weight_fn,
        )
        clone, rounds = result.clone, result.rounds
    else:
        weights = weight_fn(demos.observations) if weight_fn else None
        clone = train_bc(
            demos.observations, demos.actions, demos.episode_ids, bc_cfg,
            sample_weights=weights, progress=on_epoch,
        )
    bar.close()
    train_s = time.perf_counter() - t0
    # The clone's own normaliser (its training episodes) decides what it cannot react to.
    constant = [fields[i] for i in clone.normaliser.constant_features()]
    if constant:
        print(f"note: the demonstrations never vary {', '.join(constant)}: the clone holds"
              " them at their training value and will not react to them (demonstrations"
              " against opponents that change them would teach it)")

    metadata = {
        **observation_metadata(preset),
        "kind": "dagger" if args.dagger_rounds else "bc",
        "expert": expert_name,
        "env_config": env_config_dict,
        "package_version": flightcombat.__version__,
    }
    save_policy(args.out, clone.actor, clone.normaliser.stats(), metadata)

    tables: dict = {}
    if args.eval_episodes > 0:
        names = [n for n in args.eval_opponents.split(",") if n]
        pilots = [("clone", ClonePilot(clone_policy(clone)))]
        if not args.no_expert_eval:
            pilots.append(("expert", make_opponent(expert_name, env_config)))
        total = len(pilots) * len(names) * args.eval_episodes
        with tqdm(total=total, desc="closed loop", unit="ep", dynamic_ncols=True) as ebar:
            for who, pilot in pilots:
                report = evaluate_pilot(
                    pilot,
                    {n: make_opponent(n, env_config) for n in names},
                    args.eval_episodes,
                    seed=500_000 + args.seed,
                    config=env_config,
                    expert=make_opponent(expert_name, env_config) if who == "clone" else None,
                    pilot_name=who,
                    progress=ebar.update,
                )
                tables[who] = {"table": report.table(), "rows": report.to_dict()["rows"]}
        for who in tables:
            print(tables[who]["table"])

    digest = hashlib.sha256(args.demos.read_bytes()).hexdigest()
    card = {
        "model": str(args.out),
        "kind": metadata["kind"],
        "expert": expert_name,
        "command": " ".join(["flightcombat", *sys.argv[1:]]) if sys.argv else "",
        "dataset": {
            "path": str(args.demos),
            "sha256": digest,
            "transitions": demos.n_transitions,
            "episodes": demos.n_episodes,
            "opponents": demos.metadata.get("opponents"),
            "noise_sigma": demos.metadata.get("noise_sigma"),
        },
        "labels": int(rounds[-1]["total_labels"])
        if rounds and len(rounds) > 1
        else demos.n_transitions,
        "split": {"train_episodes": clone.train_episodes, "val_episodes": clone.val_episodes},
        "constant_features": constant,
        "epochs": clone.epochs,
        "best_epoch": clone.best_epoch,
        "val_loss": clone.best_val_loss,
        "dagger_rounds": rounds,
        "dagger_expert_sync": (not args.no_expert_sync) if args.dagger_rounds else None,
        "bc_config": {
            "hidden_sizes": list(hidden),
            "learning_rate": bc_cfg.learning_rate,
            "batch_size": bc_cfg.batch_size,
            "max_epochs": bc_cfg.max_epochs,
            "patience": bc_cfg.patience,
            "val_fraction": bc_cfg.val_fraction,
            "gun_zone_weight": bc_cfg.gun_zone_weight,
            "gun_zone_angle_deg": zone_angle_deg,
        },
        "closed_loop": {w: t["rows"] for w, t in tables.items()},
        "seed": args.seed,
        "package_version": flightcombat.__version__,
        "train_wall_s": round(train_s, 1),
    }
    card_path = Path(str(args.out) + ".card.json")
    tmp = card_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(card, indent=2, default=float))
    os.replace(tmp, card_path)
    print(
        f"model {args.out} (val loss {clone.best_val_loss:.4f}, epoch {clone.best_epoch});"
        f" card {card_path}"
    )
    return 0
