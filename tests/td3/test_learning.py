"""Long learning checks (``pytest -m slow``): Pendulum solved, and HER against no HER.

Figures measured on the 2-core dev machine are in the issue note; these tests assert the
issue's thresholds on fresh evaluation episodes, read back from the saved policy file.
"""

import tomllib
from pathlib import Path

import gymnasium as gym
import pytest

from flightcombat.td3 import TD3Config, TrainConfig, evaluate, inspect_spaces, load_policy, train
from flightcombat.td3.testing_envs import PointMassGoalEnv

ROOT = Path(__file__).resolve().parents[2]
#: Seed of the evaluation episodes, unrelated to training's and validation's seeds.
EVAL_SEED = 12345


@pytest.mark.slow
def test_pendulum_solved_within_20k_steps(tmp_path):
    doc = tomllib.loads((ROOT / "configs" / "pendulum_td3.toml").read_text())
    train_cfg = TrainConfig.from_dict({**doc["train"], "progress": False})
    assert train_cfg.total_steps <= 20_000
    res = train(
        doc["env_id"], TD3Config.from_dict(doc["td3"]), tmp_path / "run", train_config=train_cfg
    )
    env = gym.make(doc["env_id"])
    mean_return, _ = evaluate(
        load_policy(res.policy_path),
        env,
        20,
        EVAL_SEED,
        inspect_spaces(env.observation_space, env.action_space),
    )
    print(f"Pendulum-v1 after {res.steps} steps: mean return {mean_return:.1f} over 20 episodes")
    assert res.steps <= 20_000
    assert mean_return > -200


#: The same budget and hyper-parameters for both runs; only HER differs.
HER_BUDGET_STEPS = 10_000
POINT_MASS_TD3 = TD3Config(
    hidden_sizes=(64, 64),
    actor_lr=1e-3,
    critic_lr=1e-3,
    gamma=0.95,
    warmup=1000,
    warmup_unit="steps",
    her_k=4,
    buffer_size=100_000,
)


def _point_mass_success(tmp_path: Path, her: bool) -> float:
    tc = TrainConfig(
        total_steps=HER_BUDGET_STEPS,
        validation_every_episodes=50,
        validation_episodes=50,
        checkpoint_every_steps=10**9,
        save_buffer=False,
        progress=False,
        seed=0,
    )
    res = train(
        PointMassGoalEnv, POINT_MASS_TD3.replace(her=her), tmp_path / f"her_{her}", train_config=tc
    )
    env = PointMassGoalEnv()
    _, success = evaluate(
        load_policy(res.policy_path),
        env,
        200,
        EVAL_SEED,
        inspect_spaces(env.observation_space, env.action_space),
    )
    return success


@pytest.mark.slow
def test_her_reaches_goals_where_plain_td3_does_not(tmp_path):
    with_her = _point_mass_success(tmp_path, her=True)
    without = _point_mass_success(tmp_path, her=False)
    print(
        f"point mass, {HER_BUDGET_STEPS} steps: success with HER {with_her:.1%}, "
        f"without {without:.1%}"
    )
    assert with_her >= 0.9
    assert without < 0.2
