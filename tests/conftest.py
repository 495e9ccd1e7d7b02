import os

import pytest
import torch

# Under pytest-xdist (one worker per core) each worker gets its share of the cores, at least one thread; alone,
# two threads (the CI machine's cores). TORCHFRAC_TEST_THREADS overrides it on a shared machine.
_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
_DEFAULT = max(1, (os.cpu_count() or 2) // _WORKERS) if _WORKERS else 2
_THREADS = int(os.environ.get("TORCHFRAC_TEST_THREADS", str(_DEFAULT)))
torch.set_num_threads(_THREADS)
if _WORKERS:
    os.environ.setdefault("OMP_NUM_THREADS", str(_THREADS))  # the CLI runs the tests start share it too


@pytest.fixture(autouse=True)
def _deterministic():
    torch.manual_seed(0)
    yield


def pytest_report_header(config):
    from helpers import kernels_required

    if kernels_required():
        return "torchfrac: fast paths required (CI=true or TORCHFRAC_REQUIRE_KERNELS=1): one that cannot be built fails"
    return "torchfrac: fast paths that cannot be built here are skipped (set TORCHFRAC_REQUIRE_KERNELS=1 to fail)"


def pytest_collection_modifyitems(config, items):
    """Heavy tests first (stable order otherwise): the workers then finish at about the same time."""
    items.sort(key=lambda item: item.get_closest_marker("heavy") is None)
