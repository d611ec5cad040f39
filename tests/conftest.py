"""Shared fixtures of the pytest suites."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

# The shared fixtures checkout sits beside the repository (../shared/fixtures), in CI too.
SHARED_FIXTURES = Path(__file__).resolve().parents[2] / "shared" / "fixtures"


def fold_fixture_path(name: str) -> Path:
    """The path of ``shared/fixtures/fold/<name>``; skips the calling test when it is absent."""
    path = SHARED_FIXTURES / "fold" / name
    if not path.is_file():
        pytest.skip(
            f"FOLD fixture {path} is absent: the shared fixtures directory ../shared/fixtures is missing"
        )
    return path


@pytest.fixture
def fold_fixture() -> Callable[[str], Path]:
    """A function from a fixture file name (``"squaretwist.fold"``) to its path, skipping when absent."""
    return fold_fixture_path
