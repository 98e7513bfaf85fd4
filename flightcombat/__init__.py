"""flightcombat: air-combat maneuver generation with reinforcement learning.

Importing the package registers its Gymnasium environments under the ``flightcombat/``
namespace (the registration itself imports nothing heavy).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("flightcombat")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

from flightcombat import registration as _registration  # noqa: E402

_registration.register_envs()
