"""The DVC pipeline on the smoke scale, in a throw-away git+dvc copy of this repository.

To keep the suite short this reproduces the `experts` stages (every env) and two `online` stages (EvIL and BC on
Gridworld) through DVC, and runs the report on what exists. Stage processes share the suite's persistent XLA
compilation cache (tests/conftest.py), so the programs that the sweep and the resume test compile again are read
back instead. Checks: the results contract is written and `dvc status` is clean for what ran; one knob (experts,
BC, EvIL) reruns only the stages that read it; a queued 2-point sweep runs; a killed stage resumes from its
checkpoint to identical metrics.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from evil.params import load_config

# pytest-timeout counts the module fixture (eight stages) against the first test that uses it.
pytestmark = pytest.mark.timeout(1800)

REPO = Path(__file__).resolve().parent.parent
GIT = ["git", "-c", "user.email=ci@example.invalid", "-c", "user.name=ci"]


def sh(cmd, cwd, timeout=900, check=True):
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if check and out.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({out.returncode}):\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return out


def set_param(repo: Path, line_from: str, line_to: str) -> None:
    p = repo / "params.yaml"
    text = p.read_text()
    assert line_from in text, line_from
    p.write_text(text.replace(line_from, line_to, 1))


@pytest.fixture(scope="module")
def smoke_repo(tmp_path_factory) -> Path:
    repo = tmp_path_factory.mktemp("smoke") / "repo"
    listed = sh(["git", "ls-files", "--cached", "--others", "--exclude-standard"], REPO).stdout.split()
    for rel in listed:
        src = REPO / rel
        if src.is_file() and not rel.startswith(("results/", "data/")):
            (repo / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, repo / rel)
    set_param(repo, "\nscale: cpu ", "\nscale: smoke")  # the key at the start of a line, not the header's mention
    assert load_config(repo / "params.yaml").scale == "smoke"
    sh(["git", "init", "-q"], repo)
    sh([*GIT, "add", "-A"], repo)
    sh([*GIT, "commit", "-qm", "smoke copy"], repo)
    sh(["dvc", "repro", "--no-run-cache", *REPRODUCED], repo, timeout=1500)
    sh([sys.executable, "-m", "pipeline.report"], repo)
    return repo


REPRODUCED = [
    "experts",
    "online@gridworld-evil",
    "online@gridworld-bc",
    "transfer@gridworld-bc",
    "family@gridworld",
    "transfer_family@gridworld-bc",
]


def test_smoke_pipeline_writes_the_results_contract(smoke_repo):
    summary = json.loads((smoke_repo / "results/summary.json").read_text())
    assert summary["schema"] == 1 and isinstance(summary["recovery"], list)
    keys = {
        "stage",
        "env",
        "method",
        "variant",
        "seed",
        "dynamics",
        "normalized_return",
        "return",
        "cross_entropy",
        "env_steps",
        "wall_s",
    }
    assert all(keys <= set(r) for r in summary["rows"])
    assert {(r["env"], r["dynamics"]) for r in summary["rows"] if r["method"] == "expert"} == {
        (e, d) for e in ("gridworld", "pointmass", "reacher", "cartpole") for d in ("train", "val", "test")
    }
    # Stage transfer judges every method on the validation (choices) and the test (reported) dynamics.
    assert {(r["env"], r["method"], r["dynamics"]) for r in summary["rows"] if r["stage"] == "transfer"} == {
        ("gridworld", "bc", "val"),
        ("gridworld", "bc", "test"),
    }
    # The family stages: every member of both halves judged for BC and the true-reward judge, against references.
    family = summary["family"]
    members = load_config(smoke_repo / "params.yaml").families.gridworld.members
    for method in ("true_reward", "bc"):
        judged = {(r["family"], r["member"]) for r in family if r["method"] == method and r["env"] == "gridworld"}
        assert judged == {(f, m) for f in ("val", "test") for m in range(members)}, method
    assert all(r["reference_return"] == 2.0 and r["param"] == "wall_density" for r in family)  # the BFS oracle
    # The judge rescaled EvIL's reward by its one rule, and recorded the factor.
    judged = json.loads((smoke_repo / "results/online/gridworld-evil/metrics.json").read_text())["seed0"]
    assert judged["judge_reward_rule"] == "true_mean_abs" and judged["judge_reward_factor"] > 0
    claims = json.loads((smoke_repo / "results/claims.json").read_text())
    assert claims["schema"] == 1 and claims["claims"]
    assert all(c["verdict"] in ("holds", "does not hold", "not run") for c in claims["claims"])
    assert all({"id", "text", "verdict", "evidence"} <= set(c) for c in claims["claims"])
    for stem in ("train_demos", "val_demos", "test_demos", "train_heldout", "val_heldout", "test_heldout"):
        assert (smoke_repo / f"data/experts/gridworld/{stem}.npz").is_file()
    assert (smoke_repo / "data/experts/pointmass/train_demos_n1.npz").is_file()
    # The smoke profile runs two ES starts: the kept one is recorded, and the budget counts both.
    evil = json.loads((smoke_repo / "results/online/gridworld-evil/metrics.json").read_text())["seed0"]
    assert evil["kept_start"] == min(range(2), key=lambda i: evil["start_scores"][i])
    with open(smoke_repo / "results/online/gridworld-evil/curves.csv") as f:
        steps = [float(row["env_steps"]) for row in csv.DictReader(f)]
    per_generation = steps[0] / 2  # a generation's cost (k is fixed in smoke); both starts ran generations 1, 2
    assert np.diff([0, *steps]).tolist() == [2 * per_generation] * 2 + [per_generation] * 2, steps
    assert evil["env_steps"] == steps[-1]


def test_dvc_status_is_clean_after_repro(smoke_repo):
    out = sh(["dvc", "status", "--json", *REPRODUCED], smoke_repo).stdout
    assert json.loads(out) == {}, out
    online = json.loads((smoke_repo / "results/online/gridworld-bc/summary_rows.json").read_text())
    assert {r["method"] for r in online["rows"]} == {"bc"} and online["rows"][0]["stage"] == "online"


def test_one_knob_reruns_only_the_stages_that_read_it(smoke_repo):
    params = smoke_repo / "params.yaml"
    original = params.read_text()
    try:
        set_param(smoke_repo, "test_gravity: 19.6", "test_gravity: 15.0")
        changed = set(json.loads(sh(["dvc", "status", "--json", *REPRODUCED], smoke_repo).stdout))
        assert changed == {"experts@cartpole"}, changed
        set_param(smoke_repo, "      cartpole: {num_updates: 5,", "      cartpole: {num_updates: 6,")
        changed = set(json.loads(sh(["dvc", "status", "--json", *REPRODUCED], smoke_repo).stdout))
        assert changed == {"experts@cartpole"}, changed
        # A BC knob touches the BC stage only, not the experts (its judge follows once the fit's outputs change).
        set_param(smoke_repo, "gridworld: {bc: {epochs: 5}", "gridworld: {bc: {epochs: 6}")
        changed = set(json.loads(sh(["dvc", "status", "--json", *REPRODUCED], smoke_repo).stdout))
        bc = {"online@gridworld-bc"}
        assert changed == {"experts@cartpole", *bc}, changed
        # An EvIL knob reruns EvIL on that env only: not the other EvIL env, the baselines or the experts.
        # (Whatever gridworld's sigma is: the new value goes first, the old one becomes part of the comment.)
        gridworld_evil = "  gridworld:\n    strategy: open_es\n    population: 16\n    sigma:"
        set_param(smoke_repo, gridworld_evil, gridworld_evil + " 0.077 #")
        changed = set(json.loads(sh(["dvc", "status", "--json", *REPRODUCED], smoke_repo).stdout))
        assert changed == {"experts@cartpole", *bc, "online@gridworld-evil"}, changed
        # A family knob reruns that env's family and its judges, nothing upstream.
        set_param(
            smoke_repo, "      gridworld: {members: 2, num_updates: 3}", "      gridworld: {members: 2, num_updates: 4}"
        )
        changed = set(json.loads(sh(["dvc", "status", "--json", *REPRODUCED], smoke_repo).stdout))
        family = {"family@gridworld", "transfer_family@gridworld-bc"}
        assert changed == {"experts@cartpole", *bc, "online@gridworld-evil", *family}, changed
    finally:
        params.write_text(original)
    assert json.loads(sh(["dvc", "status", "--json", *REPRODUCED], smoke_repo).stdout) == {}


def test_queued_two_point_sweep_runs(smoke_repo):
    sh([*GIT, "add", "-A"], smoke_repo)
    sh([*GIT, "commit", "-qm", "smoke results", "--allow-empty"], smoke_repo)
    sh(["dvc", "exp", "run", "--queue", "experts@cartpole", "-S", "envs.cartpole.test_gravity=12.0,14.0"], smoke_repo)
    sh(["dvc", "queue", "start", "-j", "1"], smoke_repo)
    deadline = time.time() + 900
    while time.time() < deadline:
        status = sh(["dvc", "queue", "status"], smoke_repo).stdout
        if "Queued" not in status and "Running" not in status:
            break
        time.sleep(5)
    assert status.count("Success") == 2, status
    shown = json.loads(sh(["dvc", "exp", "show", "--json"], smoke_repo).stdout)
    text = json.dumps(shown)
    assert "12.0" in text and "14.0" in text


def test_killed_stage_resumes_from_checkpoint_with_identical_metrics(smoke_repo):
    # One PPO update per chunk and enough of them that the kill lands mid-run however fast the machine is.
    overrides = ["experts.cartpole.chunk=1", "experts.cartpole.num_updates=200"]
    # The run to be killed reads the suite's compilation cache but writes none: a kill mid-write would leave a cut
    # entry there for later runs.
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "1e9"}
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
