"""A long stage killed mid-run (SIGKILL) resumes from its checkpoint to the metrics an uninterrupted run gives:
`experts@cartpole` at scale=smoke, in a copy of this checkout (tests/smoke_copy.py)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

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
