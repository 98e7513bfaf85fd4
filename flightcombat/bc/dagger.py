"""DAgger (Ross, Gordon and Bagnell, 2011): the clone flies, the expert labels what it sees.

A clone trained on the expert's own flights has never seen the states its own small errors
lead to, and there its behaviour is undefined (the study named this weakness). DAgger fixes
it: in round ``i`` the executed action is the expert's with probability ``beta_i`` and the
clone's otherwise (a coin per step), the expert labels *every* visited state, the labels are
added to the dataset and the clone is retrained on the aggregate.

The expert is passed in (anything with the ``Opponent`` protocol that reads the ``SeatView``);
bc never imports the autopilot. It acts at every step, executed or not, so that a stateful
expert (PID integrators) follows the states actually flown. Watching is not enough for a
PID expert: its integrators wind up against errors it never acted on (the g loop's reaches
a full stick in seconds while a clone flies another g), so its labels stop being the
action it would take from that state (measured: validation loss 0.106 against 0.033 for
plain cloning). An expert that has a ``track(view)`` method is therefore told, after every
step the clone flew, to re-sync its memories to the action flown (``view.own_last_action``;
the autopilot's bumpless transfer) before it labels the next state (``sync_expert``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from flightcombat.bc.trainer import BCConfig, BCResult, train_bc
from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
from flightcombat.jsbsim_env.opponents import Opponent
from flightcombat.jsbsim_env.starts import START_KINDS
from flightcombat.td3.networks import Policy


@dataclass
class DaggerConfig:
    rounds: int = 4
    #: Episodes flown (and labelled) per round.
    episodes_per_round: int = 10
    #: beta_i = beta0 * beta_decay ** i for rounds i = 1.. (round 0 is the expert's demos).
    beta0: float = 0.5
    beta_decay: float = 0.5
    #: Start each round from the last clone (faster) instead of from scratch (Ross et al.).
    warm_start: bool = False
    #: After each step the clone flew, call the expert's ``track(view)`` (if it has one) so
    #: that it labels from the flight as flown (module doc); False: a pure shadow.
    sync_expert: bool = True
    seed: int = 10_000

    def __post_init__(self) -> None:
        if self.rounds < 0 or self.episodes_per_round < 1:
            raise ValueError("dagger: rounds must be >= 0 and episodes_per_round >= 1")
        if not (0.0 <= self.beta0 <= 1.0 and 0.0 <= self.beta_decay <= 1.0):
            raise ValueError("dagger: beta0 and beta_decay must lie in [0, 1]")

    def beta(self, round_index: int) -> float:
        return self.beta0 * self.beta_decay ** (round_index - 1)


@dataclass
class DaggerResult:
    clone: BCResult
    obs: np.ndarray
    actions: np.ndarray
    episode_ids: np.ndarray
    rounds: list[dict] = field(default_factory=list)

    @property
    def labels(self) -> int:
        return len(self.actions)


def clone_policy(result: BCResult, metadata: dict | None = None) -> Policy:
    """The clone as a numpy-in, numpy-out policy (also an ``Opponent`` through ``ClonePilot``)."""
    return Policy(result.actor, result.normaliser.stats(), metadata or {})


class ClonePilot:
    """A clone (or any ``Policy``) flying a seat on that seat's observation."""

    uses_observation = True

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: np.ndarray, view) -> np.ndarray:
        return self.policy(observation)


def collect_round(
    clone: Policy,
    expert: Opponent,
    opponents: Mapping[str, Opponent],
    episodes: int,
    beta: float,
    config: DogfightConfig,
    seed: int,
    first_episode_id: int,
    engagement: Engagement | None = None,
    sync_expert: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Fly ``episodes`` with the beta-mixture; return (obs, expert labels, episode ids, stats).

    With ``sync_expert``, an expert with a ``track(view)`` method re-syncs to the clone's
    action after each step the clone flew (module doc)."""
    eng = engagement or Engagement(config)
    track = getattr(expert, "track", None) if sync_expert else None
    rng = np.random.default_rng(seed)
    names = list(opponents)
    obs, labels, ids = [], [], []
    outcomes = {"win": 0, "loss": 0, "draw": 0}
    clone_steps = 0
    for k in range(episodes):
        opponent = opponents[names[k % len(names)]]
        episode_seed = int(rng.integers(2**31 - 1))
        eng.reset(np.random.default_rng(episode_seed), kind=START_KINDS[k % len(START_KINDS)])
        expert.reset(episode_seed)
        opponent.reset(episode_seed + 1)
        clone_flew = False
        while True:
            o = eng.observation(0)
            if clone_flew and track is not None:
                track(eng.views[0])
            label = np.clip(np.asarray(expert.act(o, eng.views[0]), dtype=np.float64), -1, 1)
            clone_flew = not rng.random() < beta
            if clone_flew:
                executed = clone(o)
                clone_steps += 1
            else:
                executed = label
            obs.append(o)
            labels.append(label)
            ids.append(first_episode_id + k)
            opp_obs = eng.observation_for(1, opponent)
            out = eng.step(executed, opponent.act(opp_obs, eng.views[1]))
            if out.terminated or out.truncated:
                w = {"blue": "win", "red": "loss"}.get(out.winner or "draw", "draw")
                outcomes[w] += 1
                break
    stats = {
        "episodes": episodes,
        "labels": len(labels),
        "beta": beta,
        "clone_step_share": clone_steps / max(len(labels), 1),
        **outcomes,
    }
    return np.array(obs, dtype=np.float32), np.array(labels, dtype=np.float32), np.array(ids), stats


def dagger(
    obs: np.ndarray,
    actions: np.ndarray,
    episode_ids: np.ndarray,
    expert: Opponent,
    opponents: Mapping[str, Opponent],
    *,
    env_config: DogfightConfig | None = None,
    bc_config: BCConfig | None = None,
    config: DaggerConfig | None = None,
    progress: Callable[[str], None] | None = None,
    sample_weight_fn: Callable[[np.ndarray], np.ndarray] | None = None,
) -> DaggerResult:
    """Plain BC on the demonstrations, then ``config.rounds`` DAgger rounds (module doc).

    ``sample_weight_fn(obs) -> weights`` weights each fit's loss (see ``train_bc``), applied
    to the aggregate dataset of every round.
    """
    cfg = config or DaggerConfig()
    env_config = env_config or DogfightConfig()
    eng = Engagement(env_config)
    obs = np.asarray(obs, dtype=np.float32)
    actions = np.asarray(actions, dtype=np.float32)
    episode_ids = np.asarray(episode_ids)
    def weights(o: np.ndarray) -> np.ndarray | None:
        return sample_weight_fn(o) if sample_weight_fn else None

    result = train_bc(obs, actions, episode_ids, bc_config, sample_weights=weights(obs))
    rounds = [{"round": 0, "labels": len(actions), "val_loss": result.best_val_loss}]
    next_id = int(episode_ids.max()) + 1
    for i in range(1, cfg.rounds + 1):
        beta = cfg.beta(i)
        o, a, ids, stats = collect_round(
            clone_policy(result),
            expert,
            opponents,
            cfg.episodes_per_round,
            beta,
            env_config,
            cfg.seed + i,
            next_id,
            eng,
            sync_expert=cfg.sync_expert,
        )
        next_id += cfg.episodes_per_round
        obs = np.concatenate([obs, o])
        actions = np.concatenate([actions, a])
        episode_ids = np.concatenate([episode_ids, ids])
        init = result.actor if cfg.warm_start else None
        result = train_bc(obs, actions, episode_ids, bc_config, init_actor=init,
                          sample_weights=weights(obs))
        rounds.append(
            {"round": i, **stats, "total_labels": len(actions), "val_loss": result.best_val_loss}
        )
        if progress:
            progress(
                f"dagger round {i}/{cfg.rounds}: beta {beta:.2f}, +{stats['labels']} labels,"
                f" val loss {result.best_val_loss:.4f}"
            )
    return DaggerResult(result, obs, actions, episode_ids, rounds)
