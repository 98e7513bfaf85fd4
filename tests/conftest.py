"""Suite-wide settings, loaded before any test module imports torch."""

import os

# libgomp's spinning threads steal the cores of these shared 2-core machines (a TD3 update
# took 20-40x longer at load 6); sleeping threads cost little. Only works before torch loads.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
