"""A throw-away copy of this checkout at scale=smoke, for the tests that run the real stages (the smoke pipeline,
the Sweeps page on real `dvc exp` experiments, a killed stage's resume): the files git tracks or would track,
without results/ and data/ (the stages write their own), and, for DVC, as a git repository of its own."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from evil.params import load_config

REPO = Path(__file__).resolve().parent.parent
GIT = ["git", "-c", "user.email=ci@example.invalid", "-c", "user.name=ci"]


# The stages run their seeds and sets in one process. At smoke scale a stage is compile-bound: parallel workers
# (pipeline.common.workers) would each compile the same programs at the same moment, where one process compiles
# them once and reads them back (the persistent cache helps only a later process), and the suite's other xdist
# worker has the second core anyway. Worker pools themselves are tested in tests/test_pipeline_common.py.
STAGE_ENV = {"EVIL_WORKERS": "1"}


def stage_env(**more: str) -> dict[str, str]:
    """The environment a smoke stage runs in: the suite's (its compilation cache) with `STAGE_ENV` and `more`."""
    return {**os.environ, **STAGE_ENV, **more}


def sh(cmd, cwd, timeout=900, check=True) -> subprocess.CompletedProcess:
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=stage_env())
    if check and out.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({out.returncode}):\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return out


def smoke_copy(repo: Path, git: bool = True) -> Path:
    """This checkout's files copied to `repo` with `scale: smoke`; with `git`, committed as a fresh repository."""
    listed = sh(["git", "ls-files", "--cached", "--others", "--exclude-standard"], REPO).stdout.split()
    for rel in listed:
        src = REPO / rel
        if src.is_file() and not rel.startswith(("results/", "data/")):
            (repo / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, repo / rel)
    params = repo / "params.yaml"
    text = params.read_text()
    assert "\nscale: cpu " in text  # the key at the start of a line, not the header's mention
    params.write_text(text.replace("\nscale: cpu ", "\nscale: smoke ", 1))
    assert load_config(params).scale == "smoke"
    if git:
        sh(["git", "init", "-q"], repo)
        sh([*GIT, "add", "-A"], repo)
        sh([*GIT, "commit", "-qm", "smoke copy"], repo)
    return repo
