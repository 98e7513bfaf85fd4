"""A shipped policy's output is the same bits whatever vector instructions the CPU has.

A seeded 180 s dogfight turns a policy's last bit into another fight, so MKL must not pick
its float32 kernels by the CPU (``flightcombat.MKL_CBWR``). Each case runs in a fresh
process, since MKL reads its settings when torch first multiplies.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
#: The clone's actions on 64 fixed observations, as a hash of their bytes.
FORWARD = """
import hashlib, os
import numpy as np
import flightcombat  # before torch: it sets MKL's reproducibility mode
from flightcombat.td3 import load_policy
policy = load_policy("models/bc_opponent.pt")
n_obs = len(policy.metadata["observation_fields"])
obs = np.random.default_rng(0).standard_normal((64, n_obs)).astype(np.float32)
actions = np.stack([np.asarray(policy(o), dtype=np.float32) for o in obs])
print(os.environ.get("MKL_CBWR"), hashlib.sha256(actions.tobytes()).hexdigest())
"""


def _forward(**env: str) -> tuple[str, str]:
    child_env = {k: v for k, v in os.environ.items() if not k.startswith("MKL_")}
    child_env.update(env)
    out = subprocess.run([sys.executable, "-c", FORWARD], capture_output=True, text=True,
                         env=child_env, check=True, cwd=REPO)
    mode, digest = out.stdout.split()
    return mode, digest


def test_a_policy_computes_the_same_bits_as_on_an_avx2_cpu():
    # MKL_ENABLE_INSTRUCTIONS=AVX2 caps the kernels MKL may dispatch to, as a CPU without
    # AVX-512 would (without flightcombat's setting the two differ on an AVX-512 machine:
    # checked; on a machine without AVX-512 they are the same CPU and agree anyway).
    mode, here = _forward()
    assert mode == "AVX2"  # the package's default when the environment sets none
    _, capped = _forward(MKL_ENABLE_INSTRUCTIONS="AVX2")
    assert capped == here


def test_the_users_own_mkl_setting_is_kept():
    mode, _ = _forward(MKL_CBWR="COMPATIBLE")
    assert mode == "COMPATIBLE"
