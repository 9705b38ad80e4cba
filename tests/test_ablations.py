"""Issue 16's ablations: a setting's role read from its config, its PPO-update count checked against real runs, the
budget rule, the stage's command line and settings checked before any work, and the claim judges on known files."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax
import numpy as np
import pytest
from test_es import bandit, cfg  # noqa: F401  (the bandit fixture and its small EvIL config)

from evil.ablations import diagnostic_updates, generations_for_budget, planned_updates, roles
from evil.config import EvilConfig, InnerLoopConfig, RestartConfig
from evil.contract import FAILS, HOLDS, NOT_RUN
from evil.es import make_evil
from evil.io import save_csv, save_json
from evil.params import ConfigError
from evil.runner import train_evil
from pipeline import ablate
from pipeline.claims_ablate import ABLATE_CLAIMS


def test_roles_come_from_the_config_not_the_name():
    base = EvilConfig()
    assert roles(base, 300) == {"regulariser": "distill", "schedule": "growing", "warm_start": "pi0"}
    l1 = dataclasses.replace(base, distill=dataclasses.replace(base.distill, enabled=False), l1_lambda=1e-3)
    assert roles(l1, 300)["regulariser"] == "l1"
    assert roles(dataclasses.replace(l1, l1_lambda=0.0), 300)["regulariser"] == "neither"
    assert roles(dataclasses.replace(base, l1_lambda=1e-3), 300)["regulariser"] == "distill+l1"
    fixed = dataclasses.replace(base, inner=InnerLoopConfig(fixed=8, max=12))
    full = dataclasses.replace(base, inner=InnerLoopConfig(fixed=300, max=300))
    assert roles(fixed, 300)["schedule"] == "fixed" and roles(full, 300)["schedule"] == "full"
    # "full" is relative to the judge: the same k is merely "fixed" beside a longer judge.
    assert roles(full, 3000)["schedule"] == "fixed"
    warm = {w: roles(dataclasses.replace(base, warm_start_every=w), 300)["warm_start"] for w in (0, 1, 5)}
    assert warm == {0: "pi0", 1: "previous", 5: "every_w"}
    assert roles(dataclasses.replace(base, init_policy="bc"), 300)["warm_start"] == "bc"


def test_planned_updates_are_what_a_run_spends(bandit):  # noqa: F811
    """A real EvIL run's own count (`inner_updates`, diagnostics included) is the plan plus the diagnostics: a
    growing k, warm starts and a restart, in one run (one compilation)."""
    spec, demos = bandit
    restarts = RestartConfig(count=2, select_at=3, window=2)
    c = cfg(population=4, inner=InnerLoopConfig(start=1, every=2, max=3), warm_start_every=3, restarts=restarts)
    evil = make_evil(c, spec, demos)
    generations = 6
    state, hist = train_evil(c, spec, demos, jax.random.PRNGKey(0), generations, evil=evil)
    assert int(hist["inner_updates"][-1]) == planned_updates(c, generations) + diagnostic_updates(c, generations)
    assert int(hist["env_steps"][-1]) == int(hist["inner_updates"][-1]) * c.ppo.steps_per_update


def test_the_budget_rule_fits_the_generations_or_gives_one():
    ref = EvilConfig(generations=20, population=16, inner=InnerLoopConfig(start=5, every=5, max=12))
    budget = planned_updates(ref)
    fixed = dataclasses.replace(ref, inner=InnerLoopConfig(fixed=8, max=12))
    g = generations_for_budget(fixed, budget)
    assert planned_updates(fixed, g) <= budget < planned_updates(fixed, g + 1)
    full = dataclasses.replace(ref, inner=InnerLoopConfig(fixed=300, max=300))
    assert generations_for_budget(full, budget) == 1 and planned_updates(full, 1) > budget


def _setting(name="s", budget="own", overrides=(), base=("evil.gridworld.restarts.count=1",)):
    return ablate.Setting(name, "schedule", budget, 0.5, tuple(base), tuple(overrides))


def test_settings_are_checked_by_the_one_loader_and_follow_the_profile():
    judge = "evil.gridworld.inner.{}=${{transfer.gridworld.num_updates}}"
    full = _setting(budget="equal", overrides=(judge.format("fixed"), judge.format("max")))
    for scale, judge_updates in (("cpu", 300), ("smoke", 5)):
        params = "params.yaml"
        setting = dataclasses.replace(full, base=(*full.base, f"scale={scale}"))
        cfg_, reference = ablate.configs(setting, params)
        header = ablate.budget_record(setting, cfg_, reference)
        assert header["roles"]["schedule"] == "full" and header["judge_updates"] == judge_updates
        assert cfg_.evil.gridworld.inner.fixed == judge_updates and cfg_.evil.gridworld.restarts.count == 1
        shared = max(1, round(0.5 * ablate.load_config(params, [f"scale={scale}"]).evil.gridworld.generations))
        assert reference.evil.gridworld.generations == shared
        assert header["reference_updates"] == planned_updates(reference.evil.gridworld)
    with pytest.raises(ConfigError, match="evil.gridworld.l1_lamda"):
        ablate.configs(_setting(overrides=("evil.gridworld.l1_lamda=0.1",)))
    with pytest.raises(ConfigError, match="inner.max"):
        ablate.configs(_setting(overrides=("evil.gridworld.inner.fixed=50",)))


def test_the_command_line_refuses_a_bad_group_and_share(capsys):
    with pytest.raises(SystemExit):
        ablate.parse(["x", "--group", "colour"])
    with pytest.raises(SystemExit):
        ablate.parse(["x", "--group", "schedule", "--share", "2"])
    assert "--share" in capsys.readouterr().err
    setting, _ = ablate.parse(["x", "--group", "schedule", "--base", "a=1", "--set", "b=2", "c=3"])
    assert setting.base == ("a=1",) and setting.overrides == ("b=2", "c=3")


# ---------------------------------------------------------------------------------------------- the claims


class Ev:
    def __init__(self, results):
        self.results = results


def _write(results, name, group, role, test, val, budget="own", over=False, curve=None):
    doc = {"setting": name, "group": group, "budget": budget, "over_budget": over, "generations": 3,
           "planned_updates": 10, "reference_updates": 10,
           "roles": {"regulariser": "distill", "schedule": "growing", "warm_start": "pi0", **role}}  # fmt: skip
    for i, (t, v) in enumerate(zip(test, val, strict=True)):
        doc[f"seed{i}"] = {d: {"normalized_return": x} for d, x in (("test", t), ("val", v), ("train", t))}
    save_json(results / "ablate" / name / "metrics.json", doc)
    if curve is not None:
        steps, returns = curve
        seeds = np.repeat(np.arange(len(returns)), len(steps))
        columns = {"seed": seeds, "env_steps": np.tile(steps, len(returns)), "true_return": np.concatenate(returns)}
        save_csv(results / "ablate" / name / "curves.csv", columns)


def test_claims_choose_on_validation_and_need_a_difference_above_its_se(tmp_path):
    judge = {cid: j for cid, _, j in ABLATE_CLAIMS}
    assert judge["ablate-distill-beats-l1"](Ev(tmp_path))[0] == NOT_RUN
    _write(tmp_path, "reference", "reference", {}, [0.8, 0.9, 0.85], [0.5, 0.5, 0.5])
    # Two L1 weights: the validation-best one (l1-b) is the one compared, though l1-a is better on test.
    _write(tmp_path, "l1-a", "regulariser", {"regulariser": "l1"}, [0.95, 0.9, 0.9], [0.1, 0.1, 0.1])
    _write(tmp_path, "l1-b", "regulariser", {"regulariser": "l1"}, [0.2, 0.3, 0.25], [0.6, 0.6, 0.6])
    verdict, text = judge["ablate-distill-beats-l1"](Ev(tmp_path))
    assert verdict == HOLDS and "reference 0.850" in text and "l1-b 0.250" in text, text
    _write(tmp_path, "l1-b", "regulariser", {"regulariser": "l1"}, [0.9, 0.5, 0.95], [0.6, 0.6, 0.6])
    assert judge["ablate-distill-beats-l1"](Ev(tmp_path))[0] == FAILS  # 0.85 vs 0.78 ± 0.14: within its se
    _write(tmp_path, "full", "schedule", {"schedule": "full"}, [0.1, 0.2, 0.0], [0, 0, 0], "equal", over=True)
    verdict, text = judge["ablate-growing-beats-full"](Ev(tmp_path))
    assert verdict == HOLDS and "OVER" in text


def test_warm_start_claim_counts_env_steps_to_the_reference_level(tmp_path):
    judge = {cid: j for cid, _, j in ABLATE_CLAIMS}["ablate-warm-start-faster"]
    steps = np.arange(1, 11) * 100.0
    slow = [np.linspace(0, 1, 10)] * 3  # reaches 0.9 x its final mean (1.0) at the 9th point
    fast = [np.minimum(1, np.linspace(0, 3, 10))] * 3  # by the 4th
    _write(tmp_path, "reference", "reference", {}, [0.5] * 3, [0.5] * 3, curve=(steps, slow))
    _write(tmp_path, "w5", "warm_start", {"warm_start": "every_w"}, [0.5] * 3, [0.5] * 3, curve=(steps, fast))
    verdict, text = judge(Ev(tmp_path))
    # The reference's final (mean of its last 5 points) is 0.78: 0.9 x that is first reached at its 8th point.
    assert verdict == HOLDS and "w5 400" in text and "reference 800" in text, text
    _write(tmp_path, "w5", "warm_start", {"warm_start": "every_w"}, [0.5] * 3, [0.5] * 3, curve=(steps, slow))
    assert judge(Ev(tmp_path))[0] == FAILS
    json.loads((tmp_path / "ablate" / "w5" / "metrics.json").read_text())  # the files are what the stage writes


def test_the_signal_stage_aggregates_every_pair_beside_chance(tmp_path, monkeypatch):
    """The stage's bookkeeping with the measurement replaced (the measurement itself: tests/test_es_signal.py):
    every (N, k, pair) is one task, cells hold mean / sd / se over pairs, the chance sd is 1/sqrt(dim)."""
    from pipeline import ablate_signal

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("EVIL_WORKERS", "1")
    monkeypatch.setattr(ablate_signal, "demos_of", lambda *a: None)
    fake = lambda env, params, overrides, max_k, task: {
        "cosine": 0.1 * task[1] + 0.01 * task[2], "norm_a": 1.0, "norm_b": 3.0, "dim": 100, "sigma": 0.03}  # fmt: skip
    monkeypatch.setattr(ablate_signal, "measure", fake)
    params = str(Path(__file__).resolve().parent.parent / "params.yaml")
    ablate_signal.run("gridworld", [1, 2], [4, 8], 3, params, [])
    doc = json.loads((tmp_path / "results/ablate_signal/gridworld/metrics.json").read_text())
    assert doc["chance_cosine_sd"] == pytest.approx(0.1) and len(doc["cells"]) == 4
    cell = next(c for c in doc["cells"] if (c["population"], c["k"]) == (8, 2))
    assert cell["cosine_mean"] == pytest.approx(0.21) and cell["cosine_sd"] == pytest.approx(0.01)
    assert cell["cosine_se"] == pytest.approx(0.01 / np.sqrt(3)) and cell["norm_mean"] == pytest.approx(2.0)
    lines = (tmp_path / "results/ablate_signal/gridworld/signal.csv").read_text().splitlines()
    assert lines[0] == "population,k,pair,cosine,norm_a,norm_b" and len(lines) == 1 + 12
