"""Shared test fixtures: where the real motion capture lives, and off-screen rendering."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

REPO = Path(__file__).resolve().parents[1]
SHARED_MOCAP = REPO.parent / "shared" / "mocap"
CMU_DIR = SHARED_MOCAP / "cmu"
BANDAI_DIR = SHARED_MOCAP / "bandai-namco"


@pytest.fixture(scope="session")
def cmu_dir() -> Path:
    if not CMU_DIR.is_dir():
        pytest.fail(f"real CMU clips expected at {CMU_DIR}")
    return CMU_DIR


@pytest.fixture(scope="session")
def bandai_dir() -> Path:
    if not BANDAI_DIR.is_dir():
        pytest.fail(f"real Bandai Namco clips expected at {BANDAI_DIR}")
    return BANDAI_DIR
