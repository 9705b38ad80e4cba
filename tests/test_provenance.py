"""The report stage records results/provenance.json: the commit, whether tracked sources had uncommitted changes,
the params.yaml and dvc.lock digests and the date; and the dashboard computes the same dvc.lock digest."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest

from pipeline import report

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # `app` is not an installed package: the dashboard runs from a checkout
    sys.path.insert(0, str(REPO))
GIT = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
PARAMS = b"scale: smoke\nseeds: 2\n"
LOCK = (
    "schema: '2.0'\nstages:\n  experts@gridworld:\n    cmd: python -m pipeline.experts gridworld\n    deps:\n"
    "    - path: evil/a.py\n      md5: 1\n  report:\n    cmd: python -m pipeline.report\n    outs:\n"
    "    - path: results/summary.json\n      md5: 2\n"
)


def git(repo: Path, *args: str) -> str:
    return subprocess.run([*GIT, *args], cwd=repo, check=True, capture_output=True, text=True).stdout


@pytest.fixture
def project(tmp_path: Path) -> Path:
    """A committed project: params.yaml, dvc.lock, a source file, results/ and data/ (tracked)."""
    repo = tmp_path / "project"
    (repo / "results").mkdir(parents=True)
    (repo / "data").mkdir()
    (repo / "params.yaml").write_bytes(PARAMS)
    (repo / "dvc.lock").write_text(LOCK)
    (repo / "code.py").write_text("x = 1\n")
    (repo / "results" / "old.json").write_text("{}")
    (repo / "data" / "demos.npz").write_text("d")
    git(repo, "init", "-q")
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", "first")
    return repo


def test_report_writes_provenance(project):
    before = datetime.now(UTC).replace(microsecond=0)
    report.run(project / "results")
    record = json.loads((project / "results" / "provenance.json").read_text())
    assert set(record) == {"commit", "dirty", "params_digest", "dvc_lock_digest", "date", "host"}
    # The machine: XLA compiles for its CPU, so it is part of what made the numbers.
    import jax

    assert record["host"]["jax"] == jax.__version__ and record["host"]["machine"] == platform.machine()
    assert record["host"]["cpu"] and record["host"]["xla_flags"] == os.environ.get("XLA_FLAGS")
    assert record["commit"] == git(project, "rev-parse", "HEAD").strip()
    assert record["dirty"] is False
    assert record["params_digest"] == hashlib.sha256(PARAMS).hexdigest()
    assert record["dvc_lock_digest"] == report.lock_digest(LOCK.encode())
    assert before <= datetime.fromisoformat(record["date"]) <= datetime.now(UTC) + timedelta(seconds=1)
    # The report's own summary and claims beside it.
    assert (project / "results" / "summary.json").is_file() and (project / "results" / "claims.json").is_file()


def test_outputs_and_the_lock_do_not_make_the_tree_dirty_but_sources_do(project):
    (project / "dvc.lock").write_text(LOCK + "  other:\n    cmd: x\n")
    (project / "results" / "old.json").write_text('{"new": 1}')
    (project / "data" / "demos.npz").write_text("e")
    (project / "untracked.py").write_text("not tracked: not a change to the commit's sources")
    assert report.provenance(project)["dirty"] is False
    (project / "code.py").write_text("x = 2\n")
    assert report.provenance(project)["dirty"] is True
    (project / "code.py").write_text("x = 1\n")
    git(project, "mv", "code.py", "renamed.py")  # a staged rename is a change too
    assert report.provenance(project)["dirty"] is True


def test_project_in_a_subfolder_of_the_repository(tmp_path, project):
    # The outputs to leave out are the project's, wherever it sits in the repository.
    (project / "sub").mkdir()
    for name in ("params.yaml", "dvc.lock"):
        (project / "sub" / name).write_bytes((project / name).read_bytes())
    (project / "sub" / "results").mkdir()
    (project / "sub" / "results" / "a.json").write_text("1")
    git(project, "add", "-A")
    git(project, "commit", "-qm", "sub")
    (project / "sub" / "results" / "a.json").write_text("2")
    assert report.provenance(project / "sub")["dirty"] is False
    (project / "sub" / "params.yaml").write_text("changed: 1\n")
    assert report.provenance(project / "sub")["dirty"] is True


def test_no_git_gives_a_null_commit(project, monkeypatch, tmp_path):
    empty = tmp_path / "no-programs"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))  # no git to be found
    record = report.provenance(project)
    assert record["commit"] is None and record["dirty"] is None
    assert record["params_digest"] == hashlib.sha256(PARAMS).hexdigest()


def test_outside_a_repository_and_without_params_or_lock(tmp_path):
    results = tmp_path / "loose" / "results"
    results.mkdir(parents=True)
    report.run(results)
    record = json.loads((results / "provenance.json").read_text())
    if subprocess.run(["git", "-C", str(results), "rev-parse"], capture_output=True).returncode != 0:
        assert record["commit"] is None and record["dirty"] is None
    assert record["params_digest"] is None and record["dvc_lock_digest"] is None


def test_a_hanging_git_is_given_up_on(project, monkeypatch, tmp_path):
    programs = tmp_path / "slow-git"
    programs.mkdir()
    fake = programs / "git"
    fake.write_text(f"#!{sys.executable}\nimport time\ntime.sleep(30)\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{programs}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setattr(report, "GIT_TIMEOUT_S", 0.5)
    record = report.provenance(project)
    assert record["commit"] is None and record["params_digest"] == hashlib.sha256(PARAMS).hexdigest()


def test_lock_digest_leaves_out_only_the_report_entry():
    digest = report.lock_digest(LOCK.encode())
    without_report = LOCK[: LOCK.index("  report:")]
    assert digest == report.lock_digest(without_report.encode())
    assert digest == report.lock_digest(LOCK.replace("md5: 2", "md5: 3").encode())  # the report's own outs
    assert digest != report.lock_digest(LOCK.replace("md5: 1", "md5: 9").encode())  # another stage's deps
    assert digest != report.lock_digest(LOCK.replace("schema: '2.0'", "schema: '3.0'").encode())
    # A stage after the report's block is kept.
    after = LOCK + "  transfer@x:\n    cmd: y\n"
    assert report.lock_digest(after.encode()) != digest


@pytest.mark.parametrize("text", [LOCK, LOCK.replace("\n", "\r\n"), "not: [yaml", ""])
def test_the_dashboard_computes_the_same_lock_digest(text):
    from app import provenance  # the app's copy (the app must not import the pipeline: it pulls in JAX)

    assert provenance.lock_digest(text.encode()) == report.lock_digest(text.encode())


def test_the_dashboard_computes_the_same_digest_of_this_repositorys_lock():
    from app import provenance

    lock = REPO / "dvc.lock"
    assert lock.is_file(), f"{lock} is tracked in git: every checkout has it"
    text = lock.read_bytes()
    assert provenance.lock_digest(text) == report.lock_digest(text)
    assert b"\n  report:\n" not in text or report.lock_digest(text) != hashlib.sha256(text).hexdigest()
