"""Keep torch to one thread in the tests: the machine's 2 cores are shared, and OpenMP
threads that spin-wait on a busy machine make small products hundreds of times slower.
Trainings inside the tests that pick their own thread count get sleeping (not spinning)
OpenMP workers, as ``flightcombat train`` gives them (effective if torch is not loaded yet).
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import pytest  # noqa: E402
import torch  # noqa: E402


@pytest.fixture(autouse=True)
def _one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
