"""TD3 (+ Hindsight Experience Replay, + demonstrations) for any Gymnasium ``Box``-action env.

Stable interface (other rooms build on these names; change them only with their owners):

Configuration
    ``TD3Config``: every hyper-parameter, reference defaults, ``TD3Config.from_dict(toml_table)``
    (unknown keys, wrong types and out-of-range values raise ``ValueError`` naming the key).
    ``TrainConfig``: the schedule (total steps, vector envs, validation, logs, checkpoints).

Networks and policy files
    ``Actor(obs_dim, act_dim, hidden_sizes, action_low, action_high, activation)``:
    deterministic MLP, ``tanh`` scaled to the Box; ``forward`` gives env-unit actions,
    ``normalised`` the ``[-1, 1]`` output. ``TwinCritic``: both critics in one batched module.
    ``save_policy(path, actor, obs_normaliser_stats, metadata)`` / ``load_policy(path) ->
    Policy``: ``policy(obs_np) -> action_np`` (one observation or a batch; dict observations
    when ``metadata["obs_keys"]`` is set). Bad files raise ``PolicyFileError`` (a ValueError).

Agent (composable: the Dubins self-play trainer drives two of these on one buffer)
    ``TD3Agent(obs_dim, act_dim, action_low, action_high, config, device, seed)``:
    ``act(obs, noise=0.0) -> actions`` (env units; ``noise`` = std as a fraction of the
    half-range), ``random_action(n)``, ``update(batch) -> dict`` of detached 0-d tensors
    (``critic_loss``, ``q``; ``actor_loss`` and ``bc_loss`` on actor steps), ``state_dict`` /
    ``load_state_dict``.

Replay buffers (``add(...)`` with a leading env axis, ``sample(batch_size) -> Batch``)
    ``ReplayBuffer`` (uniform), ``HerReplayBuffer`` (goal dicts; ``future`` / ``final`` /
    ``episode``, ``k`` relabels; rewards *and* terminations recomputed), and
    ``DemoSeededReplayBuffer(online, demos, demo_share)`` (expert share in every batch,
    ``Batch.is_demo`` for the behaviour-cloning term ``TD3Config.bc``).
    ``flatten_goal_obs(obs)``: ``[observation, desired_goal]``, what the actor sees.

Training
    ``train(env, config, run_dir, resume=False, *, train_config, device, env_kwargs,
    eval_env, demos) -> TrainResult``: single or vector envs, flat or goal-dict observations,
    validation, CSV + TensorBoard logs, progress bar, atomic checkpoints and exact resume;
    ``init_policy`` (a policy file that starts the actor, normaliser included),
    ``policy_metadata`` (into every policy file), ``hook`` (a ``TrainingHook``, e.g. an
    opponent curriculum that changes the envs after validations; its state is checkpointed)
    and ``extra_config`` (more settings that must match on resume).
    ``evaluate(actor_fn, env, episodes, seed, spaces)``. Checkpoint problems raise
    ``CheckpointError`` (a ValueError) naming the file.

Run-dir layout: ``config.json``, ``progress.csv``, ``tb/``, ``checkpoint.pt``, ``policy.pt``,
``policy_best.pt`` (and ``training.png`` from ``flightcombat plot``).
"""

from flightcombat.td3.agent import TD3Agent
from flightcombat.td3.buffers import (
    GOAL_OBS_KEYS,
    Batch,
    BatchSampler,
    DemoSeededReplayBuffer,
    HerReplayBuffer,
    ReplayBuffer,
    flatten_goal_obs,
)
from flightcombat.td3.checkpoint import CheckpointError, read_checkpoint
from flightcombat.td3.config import TD3Config, TrainConfig
from flightcombat.td3.networks import (
    Actor,
    ObsNormaliser,
    Policy,
    PolicyFileError,
    TwinCritic,
    load_policy,
    save_policy,
)
from flightcombat.td3.trainer import TrainingHook, TrainResult, evaluate, inspect_spaces, train

__all__ = [
    "GOAL_OBS_KEYS",
    "Actor",
    "Batch",
    "BatchSampler",
    "CheckpointError",
    "DemoSeededReplayBuffer",
    "HerReplayBuffer",
    "ObsNormaliser",
    "Policy",
    "PolicyFileError",
    "ReplayBuffer",
    "TD3Agent",
    "TD3Config",
    "TrainConfig",
    "TrainResult",
    "TrainingHook",
    "TwinCritic",
    "evaluate",
    "flatten_goal_obs",
    "inspect_spaces",
    "load_policy",
    "read_checkpoint",
    "save_policy",
    "train",
]
