"""Shared test set-up: Warp's CPU backend, quietly."""

import os

os.environ.setdefault("WARP_CACHE_PATH", os.path.join(os.path.expanduser("~"), ".cache", "warp"))

import pytest  # noqa: E402
import warp as wp  # noqa: E402

wp.config.quiet = True
wp.init()


@pytest.fixture(scope="session")
def device() -> str:
    return "cpu"
