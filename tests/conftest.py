import os

import pytest
import torch

# Two threads (the CI machine's cores); TORCHFRAC_TEST_THREADS overrides it on a shared machine.
torch.set_num_threads(int(os.environ.get("TORCHFRAC_TEST_THREADS", "2")))


@pytest.fixture(autouse=True)
def _deterministic():
    torch.manual_seed(0)
    yield


def pytest_report_header(config):
    from helpers import kernels_required

    if kernels_required():
        return "torchfrac: fast paths required (CI=true or TORCHFRAC_REQUIRE_KERNELS=1): one that cannot be built fails"
    return "torchfrac: fast paths that cannot be built here are skipped (set TORCHFRAC_REQUIRE_KERNELS=1 to fail)"
