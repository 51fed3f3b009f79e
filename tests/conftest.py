from __future__ import annotations

import os
from pathlib import Path

import pytest

from app.paths import data_dir


def pytest_collection_modifyitems(config, items):
    if os.environ.get("HANDPILOT_HIL") == "1":
        return
    skip_hil = pytest.mark.skip(reason="hardware-in-the-loop test: set HANDPILOT_HIL=1 with the hardware attached")
    for item in items:
        if "hil" in item.keywords:
            item.add_marker(skip_hil)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The third-party data folder, or skip with the reason."""
    d = data_dir()
    if not d.is_dir():
        pytest.skip(f"third-party data not found at {d} (set HANDPILOT_DATA to its location)")
    return d


def require_data(*parts: str) -> Path:
    """Path inside the data folder, or skip naming what is missing."""
    p = data_dir().joinpath(*parts)
    if not p.exists():
        pytest.skip(f"needs third-party data {p} (set HANDPILOT_DATA to the shared data folder)")
    return p
