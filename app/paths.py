"""Where HandPilot finds third-party data (tests/evaluation only), models and bundled files."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent
BUNDLED_DATA_DIR = PACKAGE_DIR / "data"


def data_dir() -> Path:
    """Third-party datasets: $HANDPILOT_DATA, else ../shared/data beside the checkout.

    Read-only, for tests and evaluation. Never copied into the project.
    """
    env = os.environ.get("HANDPILOT_DATA")
    if env:
        return Path(env)
    return REPO_DIR.parent / "shared" / "data"


def models_dir() -> Path:
    """Model artifacts: $HANDPILOT_MODELS, else the checkout's models/, else /usr/share/handpilot/models."""
    env = os.environ.get("HANDPILOT_MODELS")
    if env:
        return Path(env)
    repo_models = REPO_DIR / "models"
    if repo_models.is_dir():
        return repo_models
    return Path("/usr/share/handpilot/models")
