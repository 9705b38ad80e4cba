"""A long stage killed mid-run (SIGKILL) resumes from its checkpoint to the metrics an uninterrupted run gives, in a
copy of this checkout at scale=smoke (tests/smoke_copy.py): `experts@cartpole` from its training checkpoint, and
`family@gridworld` with the task (half) it lacks (pipeline.resumable, which every task-mapping stage uses)."""

from __future__ import annotations

import io
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from smoke_copy import sh, smoke_copy, stage_env

pytestmark = pytest.mark.timeout(900)


def test_killed_stage_resumes_from_checkpoint_with_identical_metrics(tmp_path):
    smoke_repo = smoke_copy(tmp_path / "repo")
    # One PPO update per chunk, each chunk checkpointed: 50 of them outlast the 10 ms poll below on any machine
    # (and if a run ever finished first, "the killed run left its checkpoint" fails rather than passing).
    overrides = ["experts.cartpole.chunk=1", "experts.cartpole.num_updates=50"]
    # The run to be killed reads the suite's compilation cache but writes none: a kill mid-write would leave a cut
    # entry there for later runs.
    env = stage_env(PYTHONUNBUFFERED="1", JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="1e9")
    cmd = [sys.executable, "-m", "pipeline.experts", "cartpole", *overrides]
    sh(cmd, smoke_repo)
    reference = json.loads((smoke_repo / "results/experts/cartpole/metrics.json").read_text())
    ckpt_dir = smoke_repo / "checkpoints/experts/cartpole"
    assert not any(ckpt_dir.glob("*.msgpack")), "a finished run removes its checkpoints"
    proc = subprocess.Popen(cmd, cwd=smoke_repo, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 600
    while time.time() < deadline and not any(ckpt_dir.glob("train-*.msgpack")):
        assert proc.poll() is None, "the run ended before it wrote a checkpoint"
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)  # at once: a finished phase removes its checkpoint
    proc.wait()
    assert any(ckpt_dir.glob("*.msgpack")), "the killed run left its checkpoint"
    resumed = sh(cmd, smoke_repo)
    again = json.loads((smoke_repo / "results/experts/cartpole/metrics.json").read_text())
    for dyn in ("train", "test"):
        for key in ("expert_return", "random_return", "heldout_cross_entropy", "demo_return"):
            assert again[dyn][key] == reference[dyn][key], (dyn, key, again[dyn][key], reference[dyn][key])
    assert "resuming experts@cartpole" in resumed.stderr and "from its checkpoint" in resumed.stderr


def without_walls(doc):
    """A stage's JSON with its timings dropped: what must match between a resumed and an uninterrupted run."""
    if isinstance(doc, dict):
        return {k: without_walls(v) for k, v in doc.items() if not k.startswith("wall_s")}
    if isinstance(doc, list):
        return [without_walls(v) for v in doc]
    return doc


def test_killed_task_stage_resumes_with_the_tasks_it_lacks(tmp_path):
    """`family@gridworld` (two halves, kept one by one: pipeline.resumable) killed once its first half is kept: the
    old outputs stay as they were, the rerun runs only the other half, and writes what an uninterrupted run wrote."""
    repo = smoke_copy(tmp_path / "repo", git=False)
    cmd = [sys.executable, "-m", "pipeline.family", "gridworld"]
    out = repo / "results/family/gridworld"
    sh(cmd, repo)
    reference = {f.name: f.read_bytes() for f in out.iterdir()}
    assert not any((repo / "checkpoints/tasks").rglob("*.npz")), "a finished stage keeps no task results"
    env = stage_env(PYTHONUNBUFFERED="1", JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="1e9")
    proc = subprocess.Popen(cmd, cwd=repo, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    kept = repo / "checkpoints/tasks/family/gridworld"
    deadline = time.time() + 600
    while time.time() < deadline and not list(kept.glob("*/val/result.npz")):
        assert proc.poll() is None, "the run ended before it kept its first half"
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert {f.name: f.read_bytes() for f in out.iterdir()} == reference, "the killed run touched the old outputs"
    resumed = sh(cmd, repo)
    assert "family@gridworld: resuming, 1 of 2 tasks kept from an interrupted run (val)" in resumed.stderr
    assert "family@gridworld val:" not in resumed.stderr + resumed.stdout, "the kept half ran again"
    for name in ("members.json", "summary_rows.json", "metrics.json"):
        again = json.loads((out / name).read_text())
        assert without_walls(again) == without_walls(json.loads(reference[name])), name
    with np.load(out / "paths.npz") as now, np.load(io.BytesIO(reference["paths.npz"])) as before:
        assert sorted(now.files) == sorted(before.files)
        assert all(np.array_equal(now[k], before[k], equal_nan=True) for k in now.files)
    assert not kept.exists(), "the task results are removed once the outputs are in place"
