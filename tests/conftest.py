"""Shared test set-up: Warp's CPU backend, quietly."""

import os

os.environ.setdefault("WARP_CACHE_PATH", os.path.join(os.path.expanduser("~"), ".cache", "warp"))

import pytest  # noqa: E402

from gbe_warp import _warp  # noqa: E402

_warp.init()


@pytest.fixture(scope="session")
def device() -> str:
    """Warp's CPU backend by default; GBE_TEST_DEVICE=cuda:0 runs the solver tests on a GPU."""
    return os.environ.get("GBE_TEST_DEVICE", "cpu")
