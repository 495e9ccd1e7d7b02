import os

import pytest
import torch

# Two threads (the CI machine's cores); TORCHFRAC_TEST_THREADS overrides it on a shared machine.
torch.set_num_threads(int(os.environ.get("TORCHFRAC_TEST_THREADS", "2")))


@pytest.fixture(autouse=True)
def _deterministic():
    torch.manual_seed(0)
    yield
