"""Fixtures for the dashboard tests: synthetic results directories and an AppTest pointed at one."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest
from synthetic_results import write_synthetic_results
from synthetic_sweeps import write_synthetic_sweep

REPO_ROOT = Path(__file__).resolve().parents[2]
# `app` is not an installed package (the dashboard runs from a checkout); unit tests import it from here.
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))
MAIN = REPO_ROOT / "app" / "main.py"


@pytest.fixture
def complete_results(tmp_path: Path) -> Path:
    """Complete results with every dynamics: train, val (validation) and test."""
    return write_synthetic_results(tmp_path / "results")


@pytest.fixture
def results_without_val(tmp_path: Path) -> Path:
    """Complete results as written before the validation dynamics existed: train and test only."""
    return write_synthetic_results(tmp_path / "results", with_val=False)


@pytest.fixture
def empty_results(tmp_path: Path) -> Path:
    root = tmp_path / "results"
    root.mkdir()
    return root


@pytest.fixture(scope="session")
def sweep_repo(tmp_path_factory) -> Path:
    """A git + DVC project with two experiments made by `dvc exp run` (tests/app/synthetic_sweeps.py)."""
    return write_synthetic_sweep(tmp_path_factory.mktemp("sweep") / "repo")


@pytest.fixture
def open_app(monkeypatch: pytest.MonkeyPatch, request) -> Callable[[Path, str | None], AppTest]:
    """open_app(results, page) -> the app run on ``page`` (None: the default page) reading ``results``.

    The Sweeps page reads `$EVIL_REPO`, never this checkout (its experiments are not test data): a test that has
    not set it gets the two-experiment ``sweep_repo``.
    """

    def _open(results: Path, page: str | None = None) -> AppTest:
        monkeypatch.setenv("EVIL_RESULTS", str(results))
        if page is not None and page.endswith("sweeps.py") and "EVIL_REPO" not in os.environ:
            monkeypatch.setenv("EVIL_REPO", str(request.getfixturevalue("sweep_repo")))
        # Generous timeout: the test machine's 2 cores are shared.
        at = AppTest.from_file(str(MAIN), default_timeout=60)
        if page is not None:
            # The first run lands on the page, as a deep link does: one script run instead of the default page's
            # and then this one (every page renders the same elements either way; a real browser's deep link is
            # tests/browser's).
            at.switch_page(page)
        return at.run()

    return _open
