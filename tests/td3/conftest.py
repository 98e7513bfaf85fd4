"""Keep torch to one thread in the tests: the machine's 2 cores are shared, and OpenMP
threads that spin-wait on a busy machine make small products hundreds of times slower."""

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
