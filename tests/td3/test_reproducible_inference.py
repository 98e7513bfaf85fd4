"""A policy's action on one observation is the same bits on every CPU.

A seeded 180 s dogfight turns the last bit of an action into another fight, and a BLAS (MKL)
or torch's vectorised kernels round otherwise on another CPU: the main job's seeded
evaluation won 81, 76 and 82 of 100 against the autopilot on three machines. So a loaded
policy computes one observation's action with :func:`flightcombat.td3.networks.exact_forward`
(exact float64 products, a fixed summation order, float32 rounding per layer). These tests
hold it to that arithmetic, written out in plain Python, and run it in fresh processes with
the CPU-dependent kernels switched (MKL's code paths, NumPy's dispatch, ATen's capability).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from flightcombat.td3 import Actor, load_policy, save_policy
from flightcombat.td3.networks import Policy

REPO = Path(__file__).resolve().parents[2]
CLONE = REPO / "models" / "bc_opponent.pt"

#: NumPy's pairwise summation (``pairwise_sum`` in its loops): below 8 terms in order, up to
#: 128 eight interleaved partial sums, above that halves (cut at a multiple of 8), recursed.
PAIRWISE_BLOCK = 128


def _pairwise_sum(a: list[float]) -> float:
    n = len(a)
    if n < 8:
        res = 0.0
        for v in a:
            res += v
        return res
    if n <= PAIRWISE_BLOCK:
        r = a[:8]
        i = 8
        while i < n - n % 8:
            r = [r[k] + a[i + k] for k in range(8)]
            i += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        for v in a[i:]:
            res += v
        return res
    half = n // 2
    half -= half % 8
    return _pairwise_sum(a[:half]) + _pairwise_sum(a[half:])


def _f32(v: float) -> float:
    return float(np.float32(v))


def _reference(actor: Actor, x: np.ndarray) -> np.ndarray:
    """The specified arithmetic, one scalar at a time."""
    linears = [m for m in actor.net if isinstance(m, torch.nn.Linear)]
    act = actor.init_kwargs["activation"]
    h = [float(v) for v in np.asarray(x, dtype=np.float32)]
    for i, m in enumerate(linears):
        w = m.weight.detach().double().numpy()
        b = m.bias.detach().double().numpy()
        z = [_f32(_pairwise_sum([wj * hj for wj, hj in zip(row, h, strict=True)]) + bj)
             for row, bj in zip(w.tolist(), b.tolist(), strict=True)]
        if i == len(linears) - 1 or act == "tanh":
            z = [math.tanh(v) for v in z]
        elif act == "relu":
            z = [max(v, 0.0) for v in z]
        else:
            z = [v if v > 0.0 else math.expm1(v) for v in z]
        h = [_f32(v) for v in z]
    scale = actor.action_scale.double().numpy().tolist()
    bias = actor.action_bias.double().numpy().tolist()
    return np.array([_f32(c + v * s) for v, s, c in zip(h, scale, bias, strict=True)],
                    dtype=np.float32)


def _actor(activation: str, seed: int = 0) -> Actor:
    torch.manual_seed(seed)
    return Actor(11, 3, (150, 40), action_low=[-1.0, 0.0, -2.0], action_high=[1.0, 1.0, 3.0],
                 activation=activation)


@pytest.mark.parametrize("activation", ["relu", "tanh", "elu"])
def test_one_observation_is_the_specified_arithmetic(activation):
    actor = _actor(activation)
    policy = Policy(actor, None, {})
    obs = np.random.default_rng(1).standard_normal((4, 11)).astype(np.float32)
    for o in obs:
        got = policy(o)
        assert got.dtype == np.float32
        np.testing.assert_array_equal(got, _reference(actor, o))
        with torch.no_grad():  # and it is the network's function, to float32 rounding
            np.testing.assert_allclose(got, actor(torch.as_tensor(o[None]))[0].numpy(),
                                       atol=1e-5)


def test_the_shipped_clone_is_the_specified_arithmetic():
    policy = load_policy(CLONE)
    obs = np.random.default_rng(2).standard_normal((2, policy.obs_dim)).astype(np.float32)
    for o in obs:
        np.testing.assert_array_equal(policy(o),
                                      _reference(policy.actor, policy.normaliser.normalise_np(o)))


def test_a_batch_takes_the_torch_pass_and_agrees_to_rounding():
    actor = _actor("relu")
    policy = Policy(actor, None, {})
    obs = np.random.default_rng(3).standard_normal((300, 11)).astype(np.float32)
    batch = policy(obs)
    with torch.no_grad():
        np.testing.assert_array_equal(batch, actor(torch.as_tensor(obs)).numpy())
    single = np.stack([policy(o) for o in obs])
    np.testing.assert_allclose(single, batch, atol=1e-5)


def test_the_weights_are_read_when_the_policy_is_made(tmp_path):
    actor = _actor("relu")
    path = save_policy(tmp_path / "p.pt", actor, None, {})
    policy = load_policy(path)
    o = np.ones(11, dtype=np.float32)
    before = policy(o)
    with torch.no_grad():
        for p in policy.actor.parameters():
            p.add_(1.0)
    np.testing.assert_array_equal(policy(o), before)


FORWARD = """
import hashlib
import numpy as np
from flightcombat.td3 import load_policy
policy = load_policy("models/bc_opponent.pt")
obs = np.random.default_rng(0).standard_normal((64, policy.obs_dim)).astype(np.float32)
actions = np.stack([policy(o) for o in obs])
print(hashlib.sha256(actions.tobytes()).hexdigest())
"""


def _digest(**env: str) -> str:
    child_env = {k: v for k, v in os.environ.items()
                 if not k.startswith(("MKL_", "NPY_DISABLE_CPU_FEATURES", "ATEN_CPU"))}
    child_env.update(env)
    out = subprocess.run([sys.executable, "-c", FORWARD], capture_output=True, text=True,
                         env=child_env, check=True, cwd=REPO)
    return out.stdout.strip()


def _numpy_dispatch_found() -> str:
    """NumPy's dispatched (non-baseline) SIMD targets this CPU has, to switch off ("" where
    this NumPy does not say: its private module moved)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        return ""
    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f))


def test_the_same_bits_whatever_kernels_the_cpu_offers():
    here = _digest()
    variants = {
        "MKL_CBWR": "COMPATIBLE",  # MKL's plain SSE2 code path
        "MKL_ENABLE_INSTRUCTIONS": "SSE4_2",
        "ATEN_CPU_CAPABILITY": "default",  # torch's unvectorised kernels
    }
    for key, value in variants.items():
        assert _digest(**{key: value}) == here, f"{key}={value} changed the actions"
    found = _numpy_dispatch_found()
    if found:  # NumPy as on a CPU without them (on X86_V2, no AVX2 nor FMA3)
        assert _digest(NPY_DISABLE_CPU_FEATURES=found) == here
