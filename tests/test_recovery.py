"""evil.recovery: bounded leaves, the Pointmass recovery genome and its hooks, and that an override of the truth
moves the estimate with it (small scale, oracle demos)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil import recovery
from evil.config import DistillConfig, EvilConfig, InnerLoopConfig, PointmassEnv
from evil.demos import rollout
from evil.envs import make_env
from evil.es import make_evil
from evil.oracles import oracle_act_fn
from evil.ppo import PPOConfig


def test_bounded_round_trip_and_range():
    low, high = -0.5, 1.2
    x = jnp.linspace(low + 1e-3, high - 1e-3, 50)
    np.testing.assert_allclose(recovery.to_bounded(recovery.from_bounded(x, low, high), low, high), x, atol=1e-5)
    u = jnp.array([-1e3, -5.0, 0.0, 5.0, 1e3])
    y = recovery.to_bounded(u, low, high)
    assert np.all(np.asarray(y) >= low) and np.all(np.asarray(y) <= high)
    assert float(recovery.to_bounded(0.0, low, high)) == pytest.approx((low + high) / 2)
    assert np.all(np.diff(np.asarray(y)) >= 0)  # monotone: the ES moves the value the way it moves u
    assert np.isfinite(np.asarray(recovery.from_bounded(jnp.array([low, high]), low, high))).all()  # ends finite


def test_genome_to_env_params_writes_the_obstacle_leaves():
    spec = make_env("pointmass", obstacle=True, fixed_goal=True)
    init = {"obstacle_r": 0.8, "obstacle_theta": -2.0, "obstacle_radius": 0.05}
    reward = recovery.GoalRewardConfig((0.3, -0.4)).build(spec)
    genome = recovery.make_pointmass_init_genome(reward, init)(jax.random.PRNGKey(0))
    params = recovery.pointmass_genome_to_env_params(genome, spec.train_params)
    assert float(params.obstacle_r) == pytest.approx(0.8, abs=1e-5)
    assert float(params.obstacle_theta) == pytest.approx(-2.0)
    assert float(params.obstacle_radius) == pytest.approx(0.05, abs=1e-5)
    assert float(params.step_size) == float(spec.train_params.step_size)  # the rest untouched
    np.testing.assert_allclose(recovery.goal_of(genome["reward"]), [0.3, -0.4], atol=1e-5)
    # an extreme genome value stays inside the valid range
    far = {**genome, "env": {**genome["env"], "obstacle_radius": jnp.float32(50.0)}}
    assert float(recovery.pointmass_genome_to_env_params(far, spec.train_params).obstacle_radius) <= 0.6 + 1e-6


def test_goal_distance_reward_and_estimates():
    spec = make_env("pointmass", fixed_goal=True)
    reward = recovery.GoalRewardConfig((0.5, 0.25)).build(spec)
    params = reward.init(jax.random.PRNGKey(0))
    obs = jnp.array([0.5, 0.25, 0.0, 0.0])  # the reward ignores the observed goal
    assert float(reward(params, obs, jnp.zeros(2), obs)) == pytest.approx(0.0, abs=1e-5)
    far = jnp.array([-0.5, 0.25, 0.7, 0.7])
    assert float(reward(params, far, jnp.zeros(2), far)) == pytest.approx(-1.0, abs=1e-5)
    genome = {"reward": params, "env": recovery.init_env_leaves({"obstacle_r": 0.4, "obstacle_theta": 4.0,
                                                                 "obstacle_radius": 0.2})}  # fmt: skip
    est = np.asarray(recovery.pointmass_estimates(reward, genome, "goal_distance", jnp.zeros(2)))
    np.testing.assert_allclose(est, [0.5, 0.25, 0.4, 4.0 - 2 * np.pi, 0.2], atol=1e-5)  # theta wrapped
    # an MLP's goal reading: the grid point where the reward is highest (here: the same goal-distance field)
    est_mlp = np.asarray(recovery.pointmass_estimates(reward, genome, "mlp", jnp.zeros(2)))
    np.testing.assert_allclose(est_mlp[:2], [0.5, 0.25], atol=0.05)


def test_recovery_set_params():
    spec = make_env("pointmass")
    env_cfg = PointmassEnv(goal_x=0.2, goal_y=-0.3, transfer_obstacle_theta=1.0)
    ob = recovery.pointmass_set_params(spec.train_params, env_cfg, "obstacle")
    assert bool(ob.fixed_goal) and np.allclose(ob.goal, [0.2, -0.3])
    assert float(ob.obstacle_radius) == env_cfg.obstacle_radius
    assert float(recovery.pointmass_set_params(spec.train_params, env_cfg, "no-obstacle").obstacle_radius) == 0
    assert float(recovery.pointmass_set_params(spec.train_params, env_cfg, "transfer").obstacle_theta) == 1.0
    with pytest.raises(ValueError, match="unknown Pointmass recovery set"):
        recovery.pointmass_set_params(spec.train_params, env_cfg, "train")


PPO = PPOConfig(num_envs=16, num_steps=20, num_minibatches=2, lr=0.003, gamma=0.95, ent_coef=0.0, init_log_std=-0.5)


def _recover(truth: dict, generations: int = 20) -> np.ndarray:
    """A small EvIL recovery from oracle demos made under `truth` (goal and obstacle); -> final estimates[5]."""
    goal = (truth["goal_x"], truth["goal_y"])
    obstacle = {k: truth[k] for k in recovery.OBSTACLE_PARAMS}
    spec = make_env("pointmass", obstacle=True, fixed_goal=True, goal=goal, **obstacle)
    demos = jax.jit(lambda k: rollout(spec.env, spec.train_params, oracle_act_fn(spec, spec.train_params), k, 8))(
        jax.random.PRNGKey(1)
    )
    cfg = EvilConfig(population=8, sigma=0.3, lr=0.1, generations=generations, chunk=generations,
                     inner=InnerLoopConfig(fixed=6, max=6), distill=DistillConfig(enabled=False), ppo=PPO)  # fmt: skip
    cfg = dataclasses.replace(cfg, reward=recovery.GoalRewardConfig((0.0, 0.0)))
    init = {"obstacle_r": 0.3, "obstacle_theta": 0.0, "obstacle_radius": 0.15}
    reward = cfg.reward.build(spec)
    evil = make_evil(cfg, spec, demos, spec.train_params, diagnostics=False,
                     init_genome=recovery.make_pointmass_init_genome(reward, init),
                     genome_to_env_params=recovery.pointmass_genome_to_env_params)  # fmt: skip
    key = jax.random.PRNGKey(0)
    state, _ = evil.run_chunk(evil.init(key), key, generations)
    return np.asarray(recovery.pointmass_estimates(reward, evil.mean_genome(state), "goal_distance", jnp.zeros(2)))


def test_override_of_the_goal_moves_the_estimate():
    """Two truths (goal and obstacle both changed): each run's goal estimate lies nearer its own truth."""
    a = {"goal_x": 0.6, "goal_y": 0.6, "obstacle_r": 0.5, "obstacle_theta": 0.785, "obstacle_radius": 0.25}
    b = {"goal_x": -0.6, "goal_y": 0.5, "obstacle_r": 0.45, "obstacle_theta": -2.0, "obstacle_radius": 0.25}
    est_a, est_b = _recover(a), _recover(b)
    goal = lambda t: np.array([t["goal_x"], t["goal_y"]])
    d = lambda e, t: float(np.linalg.norm(e[:2] - goal(t)))
    assert d(est_a, a) < d(est_a, b) and d(est_b, b) < d(est_b, a), (est_a, est_b)


# --- the stage: inputs checked first, a smoke run writes the agreed files ---------------------------------------
REPO = __import__("pathlib").Path(__file__).resolve().parents[1]


def _write_sets(root, cfg, names=("obstacle", "no-obstacle", "transfer"), swap=None):
    """Oracle demo sets in the experts stage's layout under `root` (`swap`: (set, other) writes other's demos
    under set's name), and the transfer arena's reference returns."""
    from evil.demos import env_params_to_dict, save_demos
    from evil.io import save_json

    spec = make_env("pointmass")
    out = root / "data" / "experts" / "pointmass"
    for name in names:
        src = dict([swap]).get(name, name) if swap else name
        params = recovery.pointmass_set_params(spec.train_params, cfg.envs.pointmass, src)
        act = oracle_act_fn(spec, params)
        for kind, k in (("demos", 1), ("heldout", 2)):
            d = jax.jit(lambda key, p=params, a=act: rollout(spec.env, p, a, key, 4))(jax.random.PRNGKey(k))
            meta = dict(
                env="pointmass", dynamics=name, env_params=env_params_to_dict(params), expert_return=1.0, seed=0
            )
            save_demos(out / f"{name}_{kind}", d, kind=kind, **meta)
    save_json(root / "results" / "experts" / "pointmass" / "recovery_sets.json",
              {"transfer": {"expert_return": 1.9, "random_return": 0.02}})  # fmt: skip


def test_stage_refuses_another_sets_demos_and_a_distilled_goal_reward(tmp_path, monkeypatch):
    from evil.io import FileFormatError
    from evil.params import ConfigError, load_config
    from pipeline import underspecified

    cfg = load_config(str(REPO / "params.yaml"), ["scale=smoke"])
    _write_sets(tmp_path, cfg, swap=("obstacle", "no-obstacle"))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileFormatError, match="obstacle_demos"):
        underspecified.check_inputs("obstacle", cfg)
    underspecified.check_inputs("no-obstacle", cfg)  # its own set is fine
    bad = load_config(str(REPO / "params.yaml"), ["scale=smoke", "recovery.pointmass.evil.distill.enabled=true"])
    with pytest.raises(ConfigError, match="distill.enabled=false"):
        underspecified.check_inputs("no-obstacle", bad)


def test_stage_smoke_writes_the_agreed_files(tmp_path, monkeypatch):
    from evil.contract import read_summary
    from evil.io import load_json, load_npz
    from evil.params import load_config
    from pipeline import underspecified

    cfg = load_config(str(REPO / "params.yaml"), ["scale=smoke", "envs.pointmass.obstacle_theta=-2.0"])
    _write_sets(tmp_path, cfg)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("EVIL_WORKERS", "1")
    underspecified.run("obstacle", cfg)
    out = tmp_path / "results" / "underspecified" / "obstacle"
    doc = load_json(out / "recovered.json")
    assert doc["params"] == list(recovery.POINTMASS_PARAMS)
    theta = doc["seeds"][0]["params"]["obstacle_theta"]
    assert theta["truth"] == pytest.approx(-2.0) and theta["low"] == pytest.approx(-np.pi)
    rows, rec = read_summary(load_json(out / "summary_rows.json"), out / "summary_rows.json")
    assert len(rec) == 5 * len(cfg.seeds) and rows[0]["variant"] == "obstacle" and rows[0]["dynamics"] == "test"
    arena = load_npz(out / "arena.npz")
    g = cfg.recovery.pointmass.evil.generations
    assert arena["history"].shape == (len(cfg.seeds), g, 5) and arena["reward_learned"].shape[1:] == (41, 41)
    np.testing.assert_allclose(arena["obstacle_true"], [0.5, -2.0, 0.25], atol=1e-6)
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].split(",")[:2] == ["seed", "generation"] and len(lines) == 1 + g * len(cfg.seeds)
    assert "transfer" in load_json(out / "metrics.json")["seed0"]


def test_goal_reach_rewards_the_step_that_lands_on_the_goal():
    spec = make_env("pointmass", fixed_goal=True)
    reward = recovery.GoalReachRewardConfig((0.5, 0.5)).build(spec)
    params = reward.init(jax.random.PRNGKey(0))
    obs = jnp.array([0.4, 0.5, 0.75, 0.75])
    into, away = jnp.array([1.0, 0.0]), jnp.array([-1.0, 0.0])  # lands on (0.5, 0.5) / on (0.3, 0.5)
    r_in, r_away = float(reward(params, obs, into, obs)), float(reward(params, obs, away, obs))
    assert r_in > 0.99 and r_away == pytest.approx(float(jax.nn.sigmoid(-5.0)) - 0.02 * 0.2, abs=1e-5)  # d = 0.2
    np.testing.assert_allclose(recovery.goal_of(params), [0.5, 0.5], atol=1e-5)
