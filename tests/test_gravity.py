"""CartPole gravity recovery (issue 14): the bounded gravity leaf, recovery that follows the truth, the stage's
refusal of demos at another gravity and its output format."""

import dataclasses
import functools
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.config import CartpoleRecoveryConfig, DistillConfig, EvilConfig, InnerLoopConfig
from evil.contract import read_summary
from evil.demos import env_params_to_dict, rollout, save_demos
from evil.envs import make_env
from evil.envs.cartpole import with_gravity
from evil.io import FileFormatError
from evil.ppo import PPOConfig
from evil.recovery_gravity import (
    genome_to_env_params,
    gravity_of,
    init_genome,
    make_gravity_evil,
    recover_gravity,
    transition_error,
    transition_scale,
)

ROOT = Path(__file__).resolve().parents[1]
PPO = PPOConfig(num_envs=8, num_steps=32, num_minibatches=2, update_epochs=2, lr=0.0025)


@functools.cache
def _demos(gravity: float, n: int = 4):
    """n demonstrations at `gravity` of a stochastic balancing controller (push towards where the pole falls;
    cheaper than a PPO expert, and the recovery never sees who demonstrated), metadata as experts@cartpole's."""
    spec = make_env("cartpole")
    params = with_gravity(spec.train_params, gravity)

    def act(key, obs, state):
        return jax.random.bernoulli(key, jax.nn.sigmoid(20.0 * (obs[2] + 0.5 * obs[3]))).astype(jnp.int32)

    demos = jax.jit(lambda k: rollout(spec.env, params, act, k, n, horizon=100))(jax.random.PRNGKey(1))
    meta = dict(env="cartpole", dynamics="gravity", env_params=env_params_to_dict(params), seed=0, expert_return=0.0)
    return spec, demos, meta


def _rcfg(truth: float, **evil) -> CartpoleRecoveryConfig:
    ecfg = EvilConfig(
        population=4,
        sigma=0.1,
        lr=0.15,
        generations=12,
        chunk=1,
        eval_seeds=1,
        inner=InnerLoopConfig(start=1, fixed=1, max=1),
        distill=DistillConfig(enabled=False),
        ppo=PPO,
    )
    return CartpoleRecoveryConfig(
        gravity=truth, init_gravity=13.0, model_weight=1000.0, evil=dataclasses.replace(ecfg, **evil)
    )


def test_gravity_leaf_is_bounded_and_keeps_cartpole_consistent():
    low, high = 2.0, 30.0
    hook = genome_to_env_params(low, high)
    base = make_env("cartpole").train_params
    for u in (-1e4, -3.0, 0.0, 3.0, 1e4):
        p = hook({"env": {"gravity": jnp.float32(u)}}, base)
        assert low <= float(p.gravity) <= high  # any genome value: a valid gravity
        assert np.isclose(float(p.total_mass), base.masscart + base.masspole)  # derived fields recomputed
        assert np.isclose(float(p.polemass_length), base.masspole * base.length)
    g = [float(hook({"env": {"gravity": jnp.float32(u)}}, base).gravity) for u in (-2.0, 0.0, 2.0)]
    assert g[0] < g[1] < g[2] and np.isclose(g[1], (low + high) / 2)  # monotone, centre at u = 0
    genome = init_genome(9.8, low, high)(jax.random.PRNGKey(0))
    assert np.isclose(float(gravity_of(genome, low, high)), 9.8, rtol=1e-5)
    assert genome["reward"].size == 0  # CartPole's own reward: no reward dimensions in the ES
    with pytest.raises(ValueError, match="init_gravity 40"):
        init_genome(40.0, low, high)


def test_transition_error_is_zero_at_the_demos_gravity_only():
    spec, demos, _ = _demos(12.0, n=2)
    hook = genome_to_env_params(2.0, 30.0)
    error = jax.jit(transition_error(spec.env, hook, transition_scale(demos)))
    data = {k: jnp.asarray(getattr(demos, k)) for k in ("obs", "actions", "next_obs", "mask")}
    data["env_params"] = spec.train_params
    genome = lambda g: init_genome(g, 2.0, 30.0)(jax.random.PRNGKey(0))
    e = [float(error(genome(g), data)) for g in (9.0, 11.0, 12.0, 13.0, 16.0)]
    assert e[2] < 1e-9 < min(e[1], e[3])
    assert e[0] > e[1] and e[4] > e[3]  # grows away from the truth on both sides


def test_two_truths_give_estimates_nearer_their_own_truth():
    """The same config (start 13.0, between them) on demos at 8 and at 20: each estimate ends nearer its own
    truth than the other's, and each moved from the start towards its truth."""
    est = {}
    for truth in (8.0, 20.0):
        spec, demos, _ = _demos(truth)
        rcfg = _rcfg(truth)
        gravity, hist, _ = recover_gravity(rcfg, spec, demos, jax.random.PRNGKey(0))
        assert gravity.shape == (rcfg.evil.generations,) and np.all(np.isfinite(gravity))
        assert np.all(np.isfinite(hist["mean_fitness"]))
        est[truth] = float(gravity[-1])
    assert abs(est[8.0] - 8.0) < abs(est[8.0] - 20.0), est
    assert abs(est[20.0] - 20.0) < abs(est[20.0] - 8.0), est
    assert est[8.0] < 13.0 < est[20.0], est


def test_known_reward_mode_refuses_distillation():
    spec, demos, _ = _demos(12.0, n=2)
    rcfg = _rcfg(12.0, distill=DistillConfig(enabled=True, steps=5))
    with pytest.raises(ValueError, match="distill.enabled"):
        make_gravity_evil(rcfg, spec, demos)


def _stage_dir(tmp_path, gravity: float) -> Path:
    _, demos, meta = _demos(gravity, n=2)
    save_demos(tmp_path / "data" / "experts" / "cartpole" / "gravity_demos", demos, kind="demos", **meta)
    return tmp_path


def test_stage_refuses_demos_of_another_gravity(tmp_path, monkeypatch, capsys):
    from pipeline import gravity as stage

    monkeypatch.chdir(_stage_dir(tmp_path, 9.8))
    spec = make_env("cartpole")
    with pytest.raises(FileFormatError, match=r"gravity_demos.json: demonstrations are at gravity 9.8.*is 15.0"):
        stage.load_gravity_demos(spec, 15.0)
    stage.load_gravity_demos(spec, 9.8)  # the same file at its own gravity loads
    with pytest.raises(SystemExit) as exc:  # the CLI: exit 2, one line naming the file, before any training
        stage.main(["cartpole", "recovery.cartpole.gravity=15.0", "--params", str(ROOT / "params.yaml")])
    assert exc.value.code == 2
    assert "gravity_demos.json: demonstrations are at gravity 9.8" in capsys.readouterr().err
    assert not (tmp_path / "results").exists()


def test_stage_writes_the_agreed_format(tmp_path, monkeypatch):
    """Smoke scale, one process: recovered.json, trajectory.csv, summary_rows.json (contract), metrics.json."""
    from pipeline import gravity as stage

    monkeypatch.chdir(_stage_dir(tmp_path, 12.0))
    monkeypatch.setenv("EVIL_WORKERS", "1")
    overrides = ["scale=smoke", "seeds=[0,1]", "recovery.cartpole.gravity=12.0"]
    stage.main(["cartpole", *overrides, "--params", str(ROOT / "params.yaml")])
    out = tmp_path / "results" / "gravity" / "cartpole"
    doc = json.loads((out / "recovered.json").read_text())
    assert (doc["stage"], doc["experiment"], doc["params"]) == ("gravity", "cartpole", ["gravity"])
    entry = doc["seeds"][1]["params"]["gravity"]
    assert entry["truth"] == 12.0 and (entry["low"], entry["high"]) == (2.0, 30.0)
    assert np.isclose(entry["abs_error"], abs(entry["estimate"] - 12.0))
    assert set(doc["mean"]["gravity"]) == {"estimate", "se", "truth", "abs_error"}
    header, *rows = (out / "trajectory.csv").read_text().splitlines()
    assert header.split(",") == ["seed", "generation", "gravity", "mean_fitness"]
    assert len(rows) == 2 * 3  # smoke: 3 generations per seed
    last = rows[-1].split(",")
    assert np.isclose(float(last[2]), entry["estimate"])  # the estimate is the mean after the last generation
    _, recovery = read_summary(json.loads((out / "summary_rows.json").read_text()), "summary_rows.json")
    assert [(r["stage"], r["experiment"], r["param"], r["seed"]) for r in recovery] == [
        ("gravity", "cartpole", "gravity", 0),
        ("gravity", "cartpole", "gravity", 1),
    ]
    probe = json.loads((out / "metrics.json").read_text())["fitness_vs_gravity"]
    assert 12.0 in probe["gravity"] and len(probe["cross_entropy"]) == len(probe["gravity"])


def test_claim_judge_reads_recovered_json(tmp_path):
    from types import SimpleNamespace

    from evil.contract import FAILS, HOLDS, NOT_RUN
    from pipeline.claims import _gravity_recovered as judge_recovered

    ev = SimpleNamespace(results=tmp_path)
    assert judge_recovered(ev)[0] == NOT_RUN
    out = tmp_path / "gravity" / "cartpole"
    out.mkdir(parents=True)

    def verdict(estimates, truth):
        seeds = [{"seed": i, "params": {"gravity": {"estimate": e, "init": 9.8}}} for i, e in enumerate(estimates)]
        mean = {"gravity": {"estimate": float(np.mean(estimates)), "se": 0.1, "truth": truth, "abs_error": 0.0}}
        (out / "recovered.json").write_text(json.dumps({"seeds": seeds, "mean": mean}))
        return judge_recovered(ev)

    assert verdict([11.0, 12.5, 13.0], 12.0)[0] == HOLDS
    v, text = verdict([7.3, 14.7, 9.8], 15.0)  # 29 % off
    assert v == FAILS and "relative error 29.3%" in text
