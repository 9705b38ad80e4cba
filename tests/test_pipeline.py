"""The DVC pipeline on the smoke scale, in a throw-away git+dvc copy of this repository.

To keep the suite short this reproduces the `experts` stages (every env), two `online` stages (EvIL and BC on
Gridworld) and BC's transfer and family judges through DVC, and runs the report on what exists. Stage processes
share the suite's persistent XLA compilation cache (tests/conftest.py). Checks: the results contract is written
and `dvc status` is clean for what ran; one knob (experts, BC, EvIL, a family) reruns only the stages that read it.
A queued 2-point `dvc exp` sweep is tests/app/test_app_sweeps.py's (read back on the Sweeps page), a killed
stage's resume tests/test_stage_resume.py's: each in a copy of its own, so they run beside this one.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from smoke_copy import sh, smoke_copy

from evil.params import load_config

# pytest-timeout counts the module fixture (eight stages) against the first test that uses it.
pytestmark = pytest.mark.timeout(1800)


def set_param(repo: Path, line_from: str, line_to: str) -> None:
    p = repo / "params.yaml"
    text = p.read_text()
    assert line_from in text, line_from
    p.write_text(text.replace(line_from, line_to, 1))


def stale_stages(repo: Path) -> set[str]:
    """The stages of REPRODUCED that `dvc status` says are out of date."""
    return set(json.loads(sh(["dvc", "status", "--json", *REPRODUCED], repo).stdout))


@pytest.fixture(scope="module")
def smoke_repo(tmp_path_factory) -> Path:
    repo = smoke_copy(tmp_path_factory.mktemp("smoke") / "repo")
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
        changed = stale_stages(smoke_repo)
        assert changed == {"experts@cartpole"}, changed
        set_param(smoke_repo, "      cartpole: {num_updates: 5,", "      cartpole: {num_updates: 6,")
        changed = stale_stages(smoke_repo)
        assert changed == {"experts@cartpole"}, changed
        # A BC knob touches the BC stage only, not the experts (its judge follows once the fit's outputs change).
        set_param(smoke_repo, "gridworld: {bc: {epochs: 5}", "gridworld: {bc: {epochs: 6}")
        changed = stale_stages(smoke_repo)
        bc = {"online@gridworld-bc"}
        assert changed == {"experts@cartpole", *bc}, changed
        # An EvIL knob reruns EvIL on that env only: not the other EvIL env, the baselines or the experts.
        # (Whatever gridworld's sigma is: the new value goes first, the old one becomes part of the comment.)
        gridworld_evil = "  gridworld:\n    strategy: open_es\n    population: 16\n    sigma:"
        set_param(smoke_repo, gridworld_evil, gridworld_evil + " 0.077 #")
        changed = stale_stages(smoke_repo)
        assert changed == {"experts@cartpole", *bc, "online@gridworld-evil"}, changed
        # A family knob reruns that env's family and its judges, nothing upstream.
        set_param(
            smoke_repo, "      gridworld: {members: 2, num_updates: 3}", "      gridworld: {members: 2, num_updates: 4}"
        )
        changed = stale_stages(smoke_repo)
        family = {"family@gridworld", "transfer_family@gridworld-bc"}
        assert changed == {"experts@cartpole", *bc, "online@gridworld-evil", *family}, changed
    finally:
        params.write_text(original)
    assert stale_stages(smoke_repo) == set()


def test_an_expert_rerun_with_the_same_references_stales_no_judge(smoke_repo):
    """The judges read only the experts' references (expert and random return per dynamics), and DVC tracks just
    those keys: a new wall time in the experts' metrics (every rerun writes one) leaves them clean, a new reference
    reruns every judge of that env."""
    path = smoke_repo / "results/experts/gridworld/metrics.json"
    original = path.read_text()
    judges = {"online@gridworld-evil", "online@gridworld-bc", "transfer@gridworld-bc"}
    try:
        metrics = json.loads(original)
        metrics["train"]["train_s"] += 1.0
        path.write_text(json.dumps(metrics))
        changed = stale_stages(smoke_repo)
        assert changed == {"experts@gridworld"}, changed
        metrics["test"]["random_return"] += 0.5
        path.write_text(json.dumps(metrics))
        changed = stale_stages(smoke_repo)
        assert changed == {"experts@gridworld", *judges}, changed
    finally:
        path.write_text(original)
    assert stale_stages(smoke_repo) == set()


def test_offline_stages_write_their_rows_and_the_claims_judge_them(smoke_repo):
    """offline@2b, @2c and @bc at smoke (the stages' own CLIs): rows with no true-env steps, the models' held-out
    error, and the one claim whose variants ran judged; the others say which variants are missing."""
    for variant in ("2b", "2c", "bc"):
        sh([sys.executable, "-m", "pipeline.offline", variant], smoke_repo, timeout=900)
    sh([sys.executable, "-m", "pipeline.report"], smoke_repo)
    rows = [r for r in json.loads((smoke_repo / "results/summary.json").read_text())["rows"] if r["stage"] == "offline"]
    assert sorted((r["method"], r["variant"]) for r in rows) == [("bc", ""), ("evil", "2b"), ("evil", "2c")]
    assert all(r["env_steps"] == 0 and r["env"] == "pointmass" and r["dynamics"] == "train" for r in rows)
    # (normalised return may be null at smoke: a 10-update expert can score what a random policy scores)
    assert all(np.isfinite(r["return"]) and np.isfinite(r["cross_entropy"]) for r in rows)
    mse = {r["variant"]: r["model_heldout_mse"] for r in rows}
    assert mse[""] is None and mse["2b"] > 0 and mse["2c"] > 0
    curves = list(csv.DictReader((smoke_repo / "results/offline/2c/curves.csv").open()))
    assert [c["step"] for c in curves] == ["1", "2"] and all(np.isfinite(float(c["model_demo_mse"])) for c in curves)
    claims = {c["id"]: c for c in json.loads((smoke_repo / "results/claims.json").read_text())["claims"]}
    joint = claims["offline-joint-slows"]
    if all(r["normalized_return"] is not None for r in rows if r["variant"] in ("2b", "2c")):
        assert joint["verdict"] in ("holds", "does not hold"), joint
    else:  # a smoke expert can score what a random policy scores: then no normalisation exists
        assert joint["verdict"] == "not run" and "undefined" in joint["evidence"], joint
    assert claims["offline-beats-bc"]["verdict"] == "not run"
    assert "'2a'" in claims["offline-beats-bc"]["evidence"] and "'2d'" in claims["offline-beats-bc"]["evidence"]


def test_ablation_settings_run_from_dvc_yaml_and_the_claims_read_them(smoke_repo):
    """ablate@reference and ablate@full through DVC at smoke (their commands as dvc.yaml writes them, the `\\${...}`
    interpolation resolved under the smoke profile): rows per dynamics, roles read from the effective config, the
    budget rule, and the growing-vs-full claim judged from them."""
    sh(["dvc", "repro", "--no-run-cache", "--single-item", "ablate@reference", "ablate@full"], smoke_repo, timeout=1200)
    sh([sys.executable, "-m", "pipeline.report"], smoke_repo)
    cfg = load_config(smoke_repo / "params.yaml")
    full = json.loads((smoke_repo / "results/ablate/full/metrics.json").read_text())
    ref = json.loads((smoke_repo / "results/ablate/reference/metrics.json").read_text())
    assert ref["roles"] == {"regulariser": "distill", "schedule": "growing", "warm_start": "pi0"}
    assert full["roles"]["schedule"] == "full" and full["judge_updates"] == cfg.transfer.gridworld.num_updates
    assert ref["generations"] == max(1, round(0.5 * cfg.evil.gridworld.generations))
    assert full["reference_updates"] == ref["planned_updates"] and full["generations"] >= 1
    assert full["over_budget"] == (full["planned_updates"] > ref["planned_updates"])
    assert (smoke_repo / "data/ablate/reference/seed0/reward.json").is_file()
    rows = [r for r in json.loads((smoke_repo / "results/summary.json").read_text())["rows"] if r["stage"] == "ablate"]
    assert sorted({(r["variant"], r["dynamics"]) for r in rows}) == [
        (v, d) for v in ("full", "reference") for d in ("test", "train", "val")
    ]
    claims = {c["id"]: c for c in json.loads((smoke_repo / "results/claims.json").read_text())["claims"]}
    assert claims["ablate-growing-beats-full"]["verdict"] in ("holds", "does not hold")
    assert claims["ablate-distill-beats-l1"]["verdict"] == "not run"
    assert json.loads(sh(["dvc", "status", "--json", "ablate@reference", "ablate@full"], smoke_repo).stdout) == {}
