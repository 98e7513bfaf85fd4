"""A saved policy (a behavioural clone or a TD3 actor) as an ``Opponent`` of the dogfight env.

``gymnasium.make("flightcombat/F16Dogfight-v0", opponent="policy:models/bc_opponent.pt")``
lands here through ``flightcombat.envs``. The policy file's metadata must say which
observation preset, observation fields and action fields it was trained on; a policy from
another preset or another version of the env is refused with a clear error, never flown on
garbage inputs.

A policy trained behind envelope protection (its metadata's ``envelope_protection``, see
:mod:`flightcombat.autopilot.envelope`) flies behind the same protection wherever it is
loaded, because the protection is part of how it learned to fly; ``protection=`` overrides
that (``True``: protect a policy that was not trained with it, ``False``: fly it bare).

A residual policy (metadata ``residual``, see :mod:`flightcombat.residual`) flies its
corrections on top of the scripted base pilot it was trained on, seeing the base's action
appended to its observation; the protection then filters the sum, as in training.
A tactics policy (metadata ``tactics``) chooses its base pursuit pilot's tactic offsets,
seeing the base's pursuit mode, each choice held for the layer's ``hold_steps`` as in
training. ``base_only=True`` holds the correction or tactic at 0: the base pilot flies alone
through the same wrappers, the baseline such a policy is measured against.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flightcombat.autopilot.envelope import (
    METADATA_KEY,
    EnvelopeProtection,
    EnvelopeProtectionConfig,
)
from flightcombat.jsbsim_env.actions import ACTION_DIM
from flightcombat.jsbsim_env.engagement import DogfightConfig
from flightcombat.jsbsim_env.observations import (
    OBSERVATION_PRESET_KEY,
    PRESETS,
    check_observation_metadata,
    get_preset,
)
from flightcombat.jsbsim_env.seat import SeatView
from flightcombat.td3.networks import load_policy


class PolicyOpponent:
    """Flies a seat with a saved deterministic policy on the observation it was trained on.

    The policy's metadata names its observation preset; the opponent exposes it as
    ``observation_preset`` and the env builds that preset for its seat, so a clone made on
    one preset flies against a learner on another. The preset's fields and the action fields
    must still be the ones this version of the env defines, or the policy is refused.

    Args:
        path: a policy file written by ``flightcombat.td3.save_policy`` (clones and TD3
            actors alike), whose metadata carries ``observation_metadata(preset)``.
        config: the env's config (unused: the policy's own preset decides what it sees; kept
            so every opponent factory takes it).
        protection: ``"auto"`` (default): envelope protection as the policy's metadata says;
            ``True``: on (the metadata's settings, else the defaults); ``False``: off.
        base_only: for a residual policy, fly its base pilot alone (correction 0); refused
            for any other policy.
    """

    uses_observation = True

    def __init__(self, path: str | Path, config: DogfightConfig | None = None,
                 protection: bool | str = "auto", base_only: bool = False) -> None:
        self.path = Path(path)
        self.policy = load_policy(self.path)
        preset = self.policy.metadata.get(OBSERVATION_PRESET_KEY)
        if preset is None:
            preset = (config or DogfightConfig()).observation  # the check names what is missing
        elif preset not in PRESETS:
            raise ValueError(
                f"{self.path}: the policy was trained on the observation preset {preset!r},"
                f" which this version of the env does not have (available: {', '.join(PRESETS)})"
            )
        check_observation_metadata(self.policy.metadata, preset, str(self.path))
        self.observation_preset = preset
        from flightcombat.residual import METADATA_KEY as RESIDUAL_KEY
        from flightcombat.residual import TACTICS_KEY, residual_from_metadata

        #: The layer on a scripted pilot the policy flies through (residual or tactics), or None.
        self.residual = residual_from_metadata(self.policy.metadata, config, str(self.path))
        n_fields = len(get_preset(preset))
        act_dim = ACTION_DIM
        if self.residual is not None:
            n_fields += len(self.residual.extra_fields)
            act_dim = self.residual.action_dim
        if self.policy.obs_dim != n_fields or self.policy.act_dim != act_dim:
            raise ValueError(
                f"{self.path}: the policy maps {self.policy.obs_dim} observations to"
                f" {self.policy.act_dim} actions; the {preset!r} env has {n_fields} and"
                f" {act_dim}" + (" (its fields and its base pilot's)"
                                 if self.residual is not None else "")
            )
        if base_only and self.residual is None:
            raise ValueError(f"{self.path} is not a residual or tactics policy (no"
                             f" {RESIDUAL_KEY!r} or {TACTICS_KEY!r} in its metadata): only such"
                             " a policy has a base pilot to fly alone")
        self._held: np.ndarray | None = None
        self._steps = 0
        self.base_only = base_only
        self.name = f"policy:{self.path}"
        self.envelope = self._envelope(protection, config)

    def _envelope(self, protection: bool | str, config: DogfightConfig | None
                  ) -> EnvelopeProtection | None:
        if protection not in ("auto", True, False):
            raise ValueError(f"protection must be 'auto', True or False, got {protection!r}")
        settings = self.policy.metadata.get(METADATA_KEY)
        if settings is not None and not isinstance(settings, dict):
            raise ValueError(
                f"{self.path}: metadata {METADATA_KEY!r} must be a table of settings, got"
                f" {settings!r}"
            )
        if protection is False or (protection == "auto" and settings is None):
            return None
        where = f"{self.path}: metadata {METADATA_KEY}"
        # The decision step from the env's config, not learnt from the first two views: the
        # same start then flies the same way whatever the protection flew before.
        dt_s = 1.0 / (config or DogfightConfig()).decision_rate_hz
        return EnvelopeProtection(EnvelopeProtectionConfig.from_dict(settings or {}, where),
                                  dt_s=dt_s)

    def reset(self, seed: int | None = None) -> None:
        if self.envelope is not None:
            self.envelope.reset(seed)
        if self.residual is not None:
            self.residual.reset(seed)
        self._held, self._steps = None, 0

    def act(self, observation: np.ndarray, view: SeatView) -> np.ndarray:
        if self.residual is None:
            action = self.policy(observation)
        else:
            layer = self.residual
            seen = layer.observe(observation, view)  # a residual's base pilot flies its step
            # A decision is held for the layer's hold_steps, as in training.
            if self._held is None or self._steps % layer.hold_steps == 0:
                self._held = (np.zeros(layer.action_dim) if self.base_only
                              else self.policy(seen))
            self._steps += 1
            action = layer.combine(self._held, f"{self.path}: residual action")
        if self.envelope is None:
            return action
        return self.envelope.filter(view, action)
