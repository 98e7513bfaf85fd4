"""flightcombat: air-combat maneuver generation with reinforcement learning.

Importing the package registers its Gymnasium environments under the ``flightcombat/``
namespace (the registration itself imports nothing heavy).
"""

import os
from importlib.metadata import PackageNotFoundError, version

#: MKL's conditional numerical reproducibility: the networks' float32 products take the
#: AVX2 code path on every CPU that has it. Without it MKL picks kernels by the CPU, an
#: AVX-512 machine rounds a policy's output otherwise than an AVX2 one, and a 180 s
#: dogfight turns that last bit into another fight: the main job's seeded evaluation won 81
#: of 100 against the autopilot on one machine and 76 on another. It only takes effect if
#: set before torch first multiplies; an environment that sets it keeps its own value.
MKL_CBWR = "AVX2"
os.environ.setdefault("MKL_CBWR", MKL_CBWR)

try:
    __version__ = version("flightcombat")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

from flightcombat import registration as _registration  # noqa: E402

_registration.register_envs()
