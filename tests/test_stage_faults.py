"""Stage-level faults (issue 18): every stage checks what it reads before any work, writes its outputs as one unit
(an interrupt leaves the old ones), keeps checkpoints until its outputs are in place, and discards a foreign
checkpoint. The real stage code runs in a temporary working directory (its paths are relative) with training
and judging replaced by tiny stand-ins, one process (`EVIL_WORKERS=1`), so monkeypatches reach every seed."""

from __future__ import annotations

import functools
import json
import shutil
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.checkpoint import run_chunked, save_checkpoint
from evil.demos import env_params_to_dict, rollout, save_demos
from evil.envs import make_env_from_config
from evil.evaluate import random_act_fn
from evil.io import FileFormatError, load_json, save_json
from evil.params import load_config
from evil.ppo import init_agent
from pipeline import common, experts, methods, online, transfer
from pipeline.judge import judge_ppo

REPO = Path(__file__).resolve().parent.parent
ENV = "gridworld"


@pytest.fixture(scope="module")
def cfg():
    return load_config(REPO / "params.yaml", ["scale=smoke", "seeds=[0,1]"])


@pytest.fixture(scope="module")
def expert_files(cfg, tmp_path_factory):
    """A valid data/experts/gridworld and results/experts/gridworld/metrics.json (random-policy demos)."""
    root = tmp_path_factory.mktemp("experts")
    spec = make_env_from_config(cfg.envs, ENV)
    base = spec.train_params  # one compiled rollout: the dynamics differ in their walls only
    act = lambda p: random_act_fn(spec.env, p)
    one = jax.jit(lambda walls, k: rollout(spec.env, base.replace(walls=walls), act(base.replace(walls=walls)), k, 4))
    roll = lambda p, k: one(p.walls, k)
    metrics = {"env": ENV, "seed": 0}
    for i, dyn in enumerate(("train", "val", "test")):
        params = spec.params(dyn)
        meta = dict(env=ENV, dynamics=dyn, env_params=env_params_to_dict(params), expert_return=1.0, seed=0)
        for kind in ("demos", "heldout"):
            demos = roll(params, jax.random.PRNGKey(10 * i + (kind == "heldout")))
            save_demos(root / "data/experts" / ENV / f"{dyn}_{kind}", demos, kind=kind, **meta)
        metrics[dyn] = {"expert_return": 1.0, "random_return": 0.0}
    save_json(root / "results/experts" / ENV / "metrics.json", metrics)
    return root


@pytest.fixture
def world(expert_files, tmp_path, monkeypatch):
    """A working directory with the expert files; one process for every seed."""
    shutil.copytree(expert_files, tmp_path, dirs_exist_ok=True)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("EVIL_WORKERS", "1")
    return tmp_path


def fake_bc(cfg, judged, interrupt_seed=None):
    """Stand-ins for BC's fit (the judges' initial network) and its judge (reads the saved policy)."""
    spec = make_env_from_config(cfg.envs, ENV)
    agent = init_agent(judge_ppo(cfg, ENV), jax.random.PRNGKey(0), spec.obs_dim, spec.action_dim, spec.discrete)
    m = {"epochs_run": 2, "val_loss": jnp.ones(3), "train_loss": jnp.ones(3), "best_epoch": 1, "best_val_loss": 1.0}

    def judge(cfg, spec, env_params, dynamics, seed_dir, key):
        assert (seed_dir / "agent.msgpack").is_file()  # the judge reads the staged policy
        if seed_dir.name == f"seed{interrupt_seed}":
            raise KeyboardInterrupt  # SIGINT in the judge phase, after seed 0 was judged
        judged.append(seed_dir.name)
        return {"return": 1.0, "normalized_return": 0.5, "cross_entropy": 0.7}

    return (lambda bcfg, ppo, spec: lambda key, demos: (agent, m)), judge


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def old_outputs(target: str) -> None:
    for path in (f"data/online/{target}/seed0/agent.msgpack", f"results/online/{target}/metrics.json"):
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text("old")


def truncate(path: str) -> None:
    Path(path).write_bytes(Path(path).read_bytes()[:100])


ONLINE_FAULTS = {  # fault -> the file the message must name
    "expert metrics missing": "results/experts/gridworld/metrics.json",
    "no train reference": "results/experts/gridworld/metrics.json",
    "held-out demos truncated": "data/experts/gridworld/train_heldout.npz",
    "no EvIL metrics for AIRL's budget": "results/online/gridworld-evil/metrics.json",
}


@pytest.mark.parametrize(
    ("method", "fault"),
    [(m, f) for m in ("bc", "evil", "airl") for f in ONLINE_FAULTS if m == "airl" or not f.startswith("no EvIL")],
)
def test_online_checks_every_input_before_training(world, cfg, monkeypatch, capsys, fault, method):
    target = f"gridworld-{method}"
    if method == "airl" and not fault.startswith("no EvIL"):
        save_json("results/online/gridworld-evil/metrics.json", {"seed0": {"env_steps": 1}})
    old_outputs(target)
    before = snapshot(world / "data/online") | snapshot(world / "results/online")
    if fault == "expert metrics missing":
        Path("results/experts/gridworld/metrics.json").unlink()
    elif fault == "no train reference":
        save_json("results/experts/gridworld/metrics.json", {"env": ENV, "val": {}, "test": {}})
    elif fault == "held-out demos truncated":
        truncate("data/experts/gridworld/train_heldout.npz")
    fail = lambda *a, **k: pytest.fail("trained before its inputs were checked")
    monkeypatch.setitem(methods.METHODS, method, methods.Method(fail, fail))
    with pytest.raises(SystemExit) as exit_:
        online.main([target, "scale=smoke", "--params", str(REPO / "params.yaml")])
    assert exit_.value.code == 2
    assert ONLINE_FAULTS[fault] in capsys.readouterr().err
    assert snapshot(world / "data/online") | snapshot(world / "results/online") == before


def test_online_interrupted_in_the_judge_phase_leaves_every_old_output(world, cfg, monkeypatch):
    old_outputs("gridworld-bc")
    before = snapshot(world / "data/online") | snapshot(world / "results/online")
    judged = []
    fit, judge = fake_bc(cfg, judged, interrupt_seed=1)
    monkeypatch.setattr(methods, "make_bc", fit)
    monkeypatch.setattr(methods, "judge_policy", judge)
    with pytest.raises(KeyboardInterrupt):
        online.run("gridworld-bc", cfg)
    assert judged == ["seed0"]  # seed 0 was trained, saved and judged ...
    assert snapshot(world / "data/online") | snapshot(world / "results/online") == before  # ... none of it in place
    fit, judge = fake_bc(cfg, judged)
    monkeypatch.setattr(methods, "judge_policy", judge)
    online.run("gridworld-bc", cfg)  # the rerun writes the whole set
    assert set(load_json("results/online/gridworld-bc/metrics.json")) == {"seed0", "seed1"}
    assert all(Path(f"data/online/gridworld-bc/seed{s}/agent.msgpack").read_bytes() != b"old" for s in (0, 1))
    assert not (common.CHECKPOINTS / "staging" / "online" / "gridworld-bc").exists()


def fake_evil(interrupt_seed=None, log=None):
    """An EvIL seed that checkpoints like the real one (`evil_checkpoint`, `run_chunked`) and saves a file."""

    def seed_fn(env, cfg, seed, root=Path()):
        ckpt = methods.evil_checkpoint(env, cfg, seed)
        init = lambda: {"x": np.zeros(2, np.float32), "done": np.asarray(0, np.int32)}
        state = run_chunked(
            lambda s, end: {"x": s["x"] + end, "done": np.asarray(end, np.int32)},
            init,
            4,
            2,
            ckpt,
            {"seed": seed},
            on_resume=None if log is None else log.append,
        )
        if seed == interrupt_seed:
            raise KeyboardInterrupt
        out = root / "data/online/gridworld-evil" / f"seed{seed}"
        out.mkdir(parents=True, exist_ok=True)
        (out / "reward.json").write_text(json.dumps(state["x"].tolist()))
        curves = {"seed": np.full(1, seed), "step": np.ones(1)}
        return methods.SeedResult(metrics={"env_steps": 1, "wall_s": 0.0}, row={"seed": seed}, curves=curves)

    return methods.Method(seed_fn, methods.judge_saved_reward)


def test_evil_checkpoints_are_removed_only_once_the_outputs_are_in_place(world, cfg, monkeypatch):
    ckpts = [methods.evil_checkpoint(ENV, cfg, s) for s in (0, 1)]
    monkeypatch.setitem(methods.METHODS, "evil", fake_evil(interrupt_seed=1))
    with pytest.raises(KeyboardInterrupt):
        online.run("gridworld-evil", cfg)
    assert all(c.exists() for c in ckpts) and not Path("results/online/gridworld-evil").exists()
    resumed = []
    monkeypatch.setitem(methods.METHODS, "evil", fake_evil(log=resumed))
    online.run("gridworld-evil", cfg)
    # Seed 1 resumed from its checkpoint; seed 0 had finished, so its result and files were kept whole
    # (pipeline.resumable) and it did not run again.
    assert resumed == [4]
    assert not any(c.exists() for c in ckpts) and not any(Path("checkpoints/tasks").rglob("*.npz"))
    assert set(load_json("results/online/gridworld-evil/metrics.json")) == {"seed0", "seed1"}
    for seed in (0, 1):
        assert json.loads(Path(f"data/online/gridworld-evil/seed{seed}/reward.json").read_text()) == [6.0, 6.0]


def test_a_foreign_evil_checkpoint_is_discarded_with_a_message_and_the_seed_starts_afresh(
    world, cfg, monkeypatch, capsys
):
    ckpt = methods.evil_checkpoint(ENV, cfg, 0)
    save_checkpoint(ckpt, {"x": np.full(2, 9.0, np.float32), "done": np.asarray(2, np.int32)}, {"seed": 99})
    monkeypatch.setitem(methods.METHODS, "evil", fake_evil())
    online.run("gridworld-evil", cfg)
    err = capsys.readouterr().err
    assert f"discarding the foreign checkpoint {ckpt}" in err and "starting afresh" in err
    assert json.loads(Path("data/online/gridworld-evil/seed0/reward.json").read_text()) == [6.0, 6.0]  # fresh: 2+4


def bc_online_outputs(cfg, monkeypatch):
    fit, judge = fake_bc(cfg, [])
    monkeypatch.setattr(methods, "make_bc", fit)
    monkeypatch.setattr(methods, "judge_policy", judge)
    online.run("gridworld-bc", cfg)


@pytest.mark.parametrize(
    "fault", ["val held-out truncated", "no test reference", "no online entry for seed 1", "saved policy damaged"]
)
def test_transfer_checks_every_input_before_judging(world, cfg, monkeypatch, capsys, fault):
    bc_online_outputs(cfg, monkeypatch)
    Path("results/transfer/gridworld-bc").mkdir(parents=True)
    Path("results/transfer/gridworld-bc/metrics.json").write_text("old")
    named = {
        "val held-out truncated": "data/experts/gridworld/val_heldout",
        "no test reference": "results/experts/gridworld/metrics.json",
        "no online entry for seed 1": "results/online/gridworld-bc/metrics.json",
        "saved policy damaged": "data/online/gridworld-bc/seed1/agent.msgpack",
    }[fault]
    if fault == "val held-out truncated":
        truncate(named + ".npz")
    elif fault == "no test reference":
        m = load_json(named)
        del m["test"]
        save_json(named, m)
    elif fault == "no online entry for seed 1":
        save_json(named, {k: v for k, v in load_json(named).items() if k != "seed1"})
    else:
        truncate(named)
    monkeypatch.setattr(methods, "judge_policy", lambda *a: pytest.fail("judged before its inputs were checked"))
    monkeypatch.setitem(methods.METHODS, "bc", methods.Method(methods.bc_seed, methods.judge_policy))
    with pytest.raises(SystemExit) as exit_:
        transfer.main(["gridworld-bc", "scale=smoke", "seeds=[0,1]", "--params", str(REPO / "params.yaml")])
    assert exit_.value.code == 2 and named in capsys.readouterr().err
    assert Path("results/transfer/gridworld-bc/metrics.json").read_text() == "old"


def test_a_commit_cut_short_leaves_no_metrics_beside_new_files_and_a_rerun_commits(world, monkeypatch):
    Path("results/online/x").mkdir(parents=True)
    Path("results/online/x/metrics.json").write_text("old")
    staging = common.Staging("online/x")
    for name in ("curves.csv", "metrics.json", "summary_rows.json"):
        save_json(staging.root / "results/online/x" / name, {"new": name})
    move, moved = common._move, []

    def fail_on_second(src, dst):
        if moved:
            raise OSError("disk full")  # a kill in the middle of the commit
        moved.append(dst)
        move(src, dst)

    monkeypatch.setattr(common, "_move", fail_on_second)
    with pytest.raises(OSError):
        staging.commit()
    assert moved == [Path("results/online/x/curves.csv")]
    with pytest.raises(FileFormatError, match="results/online/x/metrics.json"):
        load_json("results/online/x/metrics.json")  # what the next stage reads first: no stale metrics accepted
    monkeypatch.setattr(common, "_move", move)
    staging = common.Staging("online/x")  # the rerun: leftovers are cleared, the set written again
    for name in ("curves.csv", "metrics.json", "summary_rows.json"):
        save_json(staging.root / "results/online/x" / name, {"new": name})
    staging.commit()
    assert load_json("results/online/x/metrics.json") == {"new": "metrics.json"}
    assert not staging.root.exists()


@functools.cache
def _agent(ppo_cfg):
    from evil.envs import make_env

    spec = make_env("cartpole")
    return init_agent(ppo_cfg, jax.random.PRNGKey(0), spec.obs_dim, spec.action_dim, spec.discrete)


def fake_train_expert(ppo_cfg, env, env_params, key, num_updates, **kw):
    return _agent(ppo_cfg), {"env_steps": np.arange(num_updates), "true_return": np.zeros(num_updates)}


_ROLLOUTS: dict = {}


def fake_rollout(env, env_params, act_fn, key, num_episodes, horizon=None):
    """One random-policy cartpole rollout per size, computed once: the stage's many rollouts compile nothing."""
    if num_episodes not in _ROLLOUTS:
        with jax.ensure_compile_time_eval():
            run = jax.jit(lambda k: rollout(env, env_params, random_act_fn(env, env_params), k, num_episodes))
            _ROLLOUTS[num_episodes] = jax.device_get(run(jax.random.PRNGKey(0)))
    return _ROLLOUTS[num_episodes]


def test_an_interrupted_experts_stage_writes_no_demos_beside_old_metrics(world, cfg, monkeypatch):
    data, res = Path("data/experts/cartpole"), Path("results/experts/cartpole")
    for path in (data / "train_demos.json", res / "metrics.json"):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("old")
    before = snapshot(data) | snapshot(res)
    monkeypatch.setattr(experts, "train_expert", fake_train_expert)
    monkeypatch.setattr(experts, "rollout", fake_rollout)
    monkeypatch.setattr(experts, "demos_cross_entropy", lambda policy, agent, demos: jnp.float32(0.5))
    trajectories = experts.trajectories_for_app

    def interrupted(*a, **kw):
        raise KeyboardInterrupt  # every dynamics has been trained and rolled out: the parent's last phase

    monkeypatch.setattr(experts, "trajectories_for_app", interrupted)
    with pytest.raises(KeyboardInterrupt):
        experts.run("cartpole", cfg)
    assert snapshot(data) | snapshot(res) == before
    monkeypatch.setattr(experts, "trajectories_for_app", trajectories)
    experts.run("cartpole", cfg)
    assert {"train", "val", "test"} <= set(load_json(res / "metrics.json"))
    assert (data / "train_demos.json").read_text() != "old" and (data / "val_heldout.npz").is_file()


def test_the_report_writes_summary_and_claims_together(tmp_path, monkeypatch):
    from pipeline import report

    results = tmp_path / "results"
    results.mkdir()
    (results / "claims.json").write_text("old")

    def failing_judges(evidence):
        raise RuntimeError("a claim's judge failed")

    monkeypatch.setattr(report, "judge_all", failing_judges)
    with pytest.raises(RuntimeError):
        report.run(results)
    assert not (results / "summary.json").exists() and (results / "claims.json").read_text() == "old"
