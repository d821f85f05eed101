"""Fixtures shared by every test area."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# strict switch: an interpreter bug raises under tests instead of becoming an internal_error verdict
os.environ.setdefault("VHEVAL_STRICT", "1")

# helper programs run as subprocesses, not test modules (doctest collection would import them)
collect_ignore = ["metrics/fake_meteor.py", "pipeline/slow_run.py"]

REPO = Path(__file__).resolve().parents[1]
SHARED_VH = (REPO / ".." / "shared" / "virtualhome").resolve()
PROGRAM_ARCHIVE = SHARED_VH / "programs_processed_precond_nograb_morepreconds_scene1.tar.xz"


@pytest.fixture(autouse=True)
def _own_benchmarks_dir(tmp_path_factory: pytest.TempPathFactory,
                        monkeypatch: pytest.MonkeyPatch) -> None:
    """Built benchmarks go to a temporary folder, never the user's data dir."""
    monkeypatch.setenv("VHEVAL_BENCHMARKS", str(tmp_path_factory.mktemp("benchmarks")))


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root."""
    return REPO


@pytest.fixture(scope="session")
def shared_vh() -> Path:
    """The shared VirtualHome data folder (``../shared/virtualhome``); skips when absent."""
    if not SHARED_VH.is_dir():
        pytest.skip(f"shared VirtualHome data not found at {SHARED_VH}")
    return SHARED_VH


@pytest.fixture(scope="session")
def program_archive(shared_vh: Path) -> Path:
    """The 518-program scene-1 archive (.tar.xz), read in place."""
    return PROGRAM_ARCHIVE
