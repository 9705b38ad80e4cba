"""The sidebar of every page says which commit, params.yaml digest and date the results came from, and warns when
the project's params.yaml or dvc.lock changed since (a digest comparison standing in for `dvc status`)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest
from test_app_pages import PAGE_FILES

from app import provenance

LOCK = "schema: '2.0'\nstages:\n  experts@gridworld:\n    cmd: python -m pipeline.experts gridworld\n"


def sidebar_text(at: AppTest) -> str:
    return "\n".join(c.value for c in at.sidebar.caption)


def warnings(at: AppTest) -> list[str]:
    return [w.value for w in at.sidebar.warning]


def in_project(results: Path, params: bytes = b"seed: 1\n", lock: str | None = LOCK) -> Path:
    """Put params.yaml (and dvc.lock) beside the results, and record their digests as the report stage does."""
    project = results.parent
    (project / "params.yaml").write_bytes(params)
    if lock is not None:
        (project / "dvc.lock").write_text(lock)
    record = json.loads((results / "provenance.json").read_text())
    record["params_digest"] = hashlib.sha256(params).hexdigest()
    record["dvc_lock_digest"] = None if lock is None else provenance.lock_digest(lock.encode())
    (results / "provenance.json").write_text(json.dumps(record))
    return project


@pytest.mark.parametrize("page", [None, *PAGE_FILES])
def test_every_page_shows_commit_digest_and_date(open_app, complete_results, page):
    record = json.loads((complete_results / "provenance.json").read_text())
    at = open_app(complete_results, page)
    text = sidebar_text(at)
    assert record["commit"][:10] in text and record["params_digest"][:12] in text and record["date"] in text
    # Outside a project there is nothing to compare with, and the sidebar says so instead of warning.
    assert "not inside a project" in text and not warnings(at)


def test_the_sidebar_says_which_machine_computed_the_results(open_app, complete_results):
    text = sidebar_text(open_app(complete_results))
    assert "Computed on Example CPU 9000 (x86_64, AVX2), jax 0.10.2" in text and "another CPU" in text
    record = json.loads((complete_results / "provenance.json").read_text())
    del record["host"]  # results made before the report recorded it still open
    (complete_results / "provenance.json").write_text(json.dumps(record))
    at = open_app(complete_results)
    assert "Computed on an unrecorded machine" in sidebar_text(at) and not at.exception
    record["host"] = ["not", "a", "mapping"]
    (complete_results / "provenance.json").write_text(json.dumps(record))
    at = open_app(complete_results)
    assert any("'host' is not a mapping" in e.value for e in at.sidebar.error), [e.value for e in at.sidebar.error]


def test_fresh_results_in_a_project_warn_of_nothing(open_app, complete_results):
    in_project(complete_results)
    at = open_app(complete_results)
    assert not warnings(at) and "not inside a project" not in sidebar_text(at)


def test_changed_params_digest_shows_the_stale_warning(open_app, complete_results):
    project = in_project(complete_results)
    (project / "params.yaml").write_bytes(b"seed: 2\n")
    at = open_app(complete_results, "views/recovery.py")
    (warning,) = warnings(at)
    now = hashlib.sha256(b"seed: 2\n").hexdigest()[:12]
    assert "params.yaml` changed since these results were made" in warning and now in warning
    assert "dvc repro" in warning and "dvc status" in warning
    assert not at.exception and not at.error  # the page itself still renders


def test_changed_dvc_lock_shows_the_stale_warning(open_app, complete_results):
    project = in_project(complete_results)
    (project / "dvc.lock").write_text(LOCK.replace("gridworld\n", "reacher\n"))
    (warning,) = warnings(open_app(complete_results))
    assert "dvc.lock` changed since these results were made" in warning and "dvc repro" in warning


def test_the_report_stage_entry_of_dvc_lock_does_not_make_results_stale(open_app, complete_results):
    # DVC writes the report stage's own entry after the stage has run: it cannot be in the recorded digest.
    project = in_project(complete_results)
    (project / "dvc.lock").write_text(
        LOCK + "  report:\n    cmd: python -m pipeline.report\n    outs:\n    - path: x\n"
    )
    assert not warnings(open_app(complete_results))


def test_missing_provenance_says_it_was_not_recorded(open_app, complete_results):
    (complete_results / "provenance.json").unlink()
    at = open_app(complete_results)
    assert "no provenance recorded (results made before the report stage wrote it)" in sidebar_text(at)
    assert not at.exception and not at.error and not at.info and not warnings(at)


def test_malformed_provenance_is_named(open_app, complete_results):
    (complete_results / "provenance.json").write_text('{"commit": 3}')
    at = open_app(complete_results)
    (error,) = [e.value for e in at.sidebar.error]
    assert "provenance.json" in error and "'commit'" in error
