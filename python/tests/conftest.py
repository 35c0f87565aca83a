"""Shared helpers: the real data beside the checkout and the reference tools.

As the Rust tests do: a test needing ``../shared/data`` skips with a message when it is
absent and fails when ``DRIFTLAB_REQUIRE_DATA=1`` (CI); one needing ``allantools`` or
``pandas`` skips without it and fails when ``DRIFTLAB_REQUIRE_TOOLS=1``.
"""

from __future__ import annotations

import functools
import gzip
import os
from pathlib import Path

import numpy as np
import pytest

# python/tests → the repository root is two levels up; the data sit beside the checkout.
REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = Path(os.environ.get("DRIFTLAB_SHARED_DATA", REPO.parent / "shared" / "data"))


def _flag(name: str) -> bool:
    return os.environ.get(name, "") not in ("", "0")


def shared_data(relative: str) -> Path:
    """A file of ../shared/data, or skip (fail under DRIFTLAB_REQUIRE_DATA)."""
    path = SHARED_DATA / relative
    if path.is_file():
        return path
    message = f"{path} not found"
    if _flag("DRIFTLAB_REQUIRE_DATA"):
        pytest.fail(f"{message}, and DRIFTLAB_REQUIRE_DATA is set")
    pytest.skip(message)


def tool(module: str):
    """Import a reference tool, or skip (fail under DRIFTLAB_REQUIRE_TOOLS)."""
    try:
        return __import__(module)
    except ImportError:
        message = f"{module} not installed (pip install {module})"
        if _flag("DRIFTLAB_REQUIRE_TOOLS"):
            pytest.fail(f"{message}, and DRIFTLAB_REQUIRE_TOOLS is set")
        pytest.skip(message)


@functools.lru_cache(maxsize=None)
def _columns(path: Path):
    pd = tool("pandas")
    with gzip.open(path, "rt") as f:
        return pd.read_csv(f)


def static_log(relative: str):
    """A gzipped static CSV log of ../shared/data as a pandas DataFrame (cached)."""
    return _columns(shared_data(relative))


@pytest.fixture
def rng():
    return np.random.default_rng(20261222)
