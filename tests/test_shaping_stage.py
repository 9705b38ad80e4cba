"""Stage `shaping@gridworld-<method>` (pipeline/shaping.py), its claim (pipeline/claims_shaping.py) and the guarantee
it rests on: a potential zeroed at terminal states leaves Gridworld's optimal action sets unchanged in every state
(value iteration on the env's own step function, train and test layouts), and the check can fail."""

from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil import oracles
from evil import shaping as evil_shaping
from evil.contract import FAILS, HOLDS, NOT_RUN
from evil.demos import env_params_to_dict, rollout, save_demos
from evil.envs import gridworld, make_env_from_config
from evil.evaluate import random_act_fn
from evil.io import FileFormatError, load_json, save_json, save_reward
from evil.params import load_config
from evil.rewards import make_learned_reward
from evil.shaping import GridworldTerminal, PotentialNet, ShapedReward, terminal_of
from pipeline import shaping
from pipeline.claims_shaping import NO_CUT, SHAPING_CLAIMS, seed_ratio, shaping_cuts_steps
from pipeline.judge import judge_ppo

REPO = Path(__file__).resolve().parent.parent
CFG = load_config(REPO / "params.yaml")
SPEC = make_env_from_config(CFG.envs, "gridworld")
GAMMA = float(judge_ppo(CFG, "gridworld").gamma)
TOL = 1e-6  # an action is optimal within TOL of the state's best Q


# ------------------------------------------------------------------ the guarantee: value iteration, every state


def tabular(params):
    """Gridworld's MDP from its own `step_env`, every state: each ordered pair of distinct free goal cells x stage
    (0, 1; 2 is terminal) x free agent cell. Returns obs [S, D], next obs / next state index (-1: terminal) /
    env reward / terminated [S, 4], and which states the env can be in (the agent is never on its current goal)."""
    walls = np.asarray(params.walls)
    size = walls.shape[0]
    free = np.argwhere(~walls)
    n = len(free)
    cell = -np.ones(size * size, np.int64)
    cell[free[:, 0] * size + free[:, 1]] = np.arange(n)
    pair = np.array([(i, j) for i in range(n) for j in range(n) if i != j])
    p, stage, agent = (
        x.reshape(-1) for x in np.meshgrid(np.arange(len(pair)), np.arange(2), np.arange(n), indexing="ij")
    )
    g1, g2 = free[pair[p, 0]], free[pair[p, 1]]
    states = gridworld.EnvState(
        agent=jnp.asarray(free[agent], jnp.int32),
        goal1=jnp.asarray(g1, jnp.int32),
        goal2=jnp.asarray(g2, jnp.int32),
        stage=jnp.asarray(stage, jnp.int32),
        time=jnp.zeros(len(p), jnp.int32),
    )

    def one(s):
        step = lambda a: SPEC.env.step_env(jax.random.PRNGKey(0), s, a, params)
        nobs, ns, r, term, _ = jax.vmap(step)(jnp.arange(4))
        return SPEC.env.get_obs(s, params), nobs, ns.agent, ns.stage, r, term

    obs, nobs, nagent, nstage, r, term = (np.asarray(x) for x in jax.jit(jax.vmap(one))(states))
    nidx = (p[:, None] * 2 + np.minimum(nstage, 1)) * n + cell[nagent[..., 0] * size + nagent[..., 1]]
    nidx = np.where(term, -1, nidx)
    valid = ~np.all(free[agent] == np.where(stage[:, None] == 0, g1, g2), axis=-1)
    return SimpleNamespace(obs=obs, nobs=nobs, nidx=nidx, r=r.astype(np.float64), term=term, valid=valid, params=params)


def reward_table(mdp, fn, params) -> np.ndarray:
    """fn(params, obs, action, next_obs) at every (state, action), float64 [S, 4]: computed in float64 (weights too),
    so the tables differ from exact arithmetic by ~1e-15, far inside TOL (float32 rounding of r' ~1e-7, summed over
    an episode at γ = 0.9, can reach TOL and break the exact ties between equally short moves)."""
    with jax.enable_x64(True):
        wide = lambda x: jnp.asarray(x, jnp.float64)
        params = jax.tree.map(wide, params)
        per_state = lambda o, nxt: jax.vmap(lambda a, n: fn(params, o, a, n))(jnp.arange(4), nxt)
        table = jax.jit(jax.vmap(per_state))(wide(mdp.obs), wide(mdp.nobs))
        assert table.dtype == jnp.float64
        return np.asarray(table)


def optimal_sets(mdp, rewards: np.ndarray) -> np.ndarray:
    """bool [S, 4]: the actions within TOL of the best Q, by value iteration at the agents' gamma (to ~1e-12)."""
    v = np.zeros(len(rewards) + 1)  # the last entry: the terminal state, value 0
    for _ in range(600):
        q = rewards + GAMMA * v[mdp.nidx]
        new = np.append(q.max(-1), 0.0)
        done = np.abs(new - v).max() < 1e-12
        v = new
        if done:
            break
    q = rewards + GAMMA * v[mdp.nidx]
    return q >= q.max(-1, keepdims=True) - TOL


@pytest.fixture(scope="module", params=["train", "test"])
def mdp(request):
    return tabular(SPEC.params(request.param))


def random_potential(offset: float = 0.0):
    """A non-zero Φ: PotentialNet with random weights (its output layer too), plus `offset`."""
    net = PotentialNet(32, 1)
    phi = net.init(jax.random.PRNGKey(1), jnp.zeros(SPEC.obs_dim))
    leaves, tree = jax.tree.flatten(phi)
    keys = jax.random.split(jax.random.PRNGKey(2), len(leaves))
    phi = jax.tree.unflatten(tree, [jax.random.normal(k, x.shape) for k, x in zip(keys, leaves, strict=True)])
    phi["params"]["Dense_1"]["bias"] = phi["params"]["Dense_1"]["bias"] + offset
    return net, phi


def linear_reward():
    """A random linear reward of the one-hot grid, as EvIL's CPU reward is."""
    reward = make_learned_reward(SPEC.obs_dim, SPEC.action_dim, SPEC.discrete, layers=0)
    params = reward.init(jax.random.PRNGKey(0))
    params = jax.tree.map(lambda x: 0.3 * jax.random.normal(jax.random.PRNGKey(3), x.shape), params)
    return reward, params


def env_reward(mdp):
    """The env's own reward as a table, and a zero reward fn: r' = table + (shaping of the zero reward)."""
    return mdp.r, lambda params, obs, action, next_obs: jnp.zeros(())


def test_the_terminal_predicate_is_the_envs_own(mdp):
    predicate = terminal_of(SPEC)
    assert isinstance(predicate, GridworldTerminal) and hash(predicate) == hash(GridworldTerminal())
    found = np.asarray(jax.jit(jax.vmap(jax.vmap(predicate)))(mdp.nobs))
    np.testing.assert_array_equal(found, mdp.term)  # exactly the transitions step_env calls terminated
    assert mdp.term.any() and not mdp.term.all()


@pytest.mark.parametrize("reward", ["linear", "true"])
def test_shaping_leaves_every_states_optimal_actions_unchanged(mdp, reward):
    net, phi = random_potential()
    if reward == "linear":
        fn, params = linear_reward()
        base = reward_table(mdp, fn, params)
    else:
        base, fn = env_reward(mdp)
        params = None
    shaped_fn = ShapedReward(fn, net, GAMMA, terminal_of(SPEC))
    shaped = reward_table(mdp, shaped_fn, (params, phi)) + (base if reward == "true" else 0.0)
    assert np.abs(shaped - base).max() > 0.1  # Φ really shapes
    before, after = optimal_sets(mdp, base), optimal_sets(mdp, shaped)
    changed = np.any(before != after, axis=-1) & mdp.valid
    assert not changed.any(), f"{changed.sum()} of {mdp.valid.sum()} states' optimal action sets changed"
    if reward == "true":  # under the env's reward the optimal moves are the BFS oracle's: the MDP is the env's
        masks = jax.jit(jax.vmap(lambda o: oracles.optimal_action_mask(o, mdp.params)))(mdp.obs)
        np.testing.assert_array_equal(before[mdp.valid], np.asarray(masks)[mdp.valid])
        np.testing.assert_array_equal(after[mdp.valid], np.asarray(masks)[mdp.valid])


def test_the_check_can_fail(mdp):
    """A state-action bonus (no potential), or a potential NOT zeroed at terminal states (here a constant offset:
    then every step, the last one too, pays γΦ - Φ, a living bonus), changes some state's optimal actions."""
    base = mdp.r
    zero = lambda params, obs, action, next_obs: jnp.zeros(())
    before = optimal_sets(mdp, base)
    bonus = base + 0.3 * (np.arange(4) == 0)  # "up" pays extra: not potential-based
    assert np.any((before != optimal_sets(mdp, bonus)) & mdp.valid[:, None])
    net, phi = random_potential(offset=-5.0)
    zeroed = base + reward_table(mdp, ShapedReward(zero, net, GAMMA, terminal_of(SPEC)), (None, phi))
    not_zeroed = base + reward_table(mdp, ShapedReward(zero, net, GAMMA), (None, phi))
    assert not np.any((before != optimal_sets(mdp, zeroed)) & mdp.valid[:, None])
    assert np.any((before != optimal_sets(mdp, not_zeroed)) & mdp.valid[:, None])


def test_terminal_predicates_of_other_envs():
    assert terminal_of(SimpleNamespace(name="reacher"))(jnp.zeros(8)).dtype == jnp.bool_
    assert not bool(terminal_of(SimpleNamespace(name="reacher"))(jnp.zeros(8)))
    assert terminal_of(SimpleNamespace(name="pointmass")) is None and terminal_of(object()) is None


# ------------------------------------------------------------------------------------ the stage at smoke scale

TARGET = "gridworld-evil"
SMOKE = ["scale=smoke"]  # seeds [0], 5 judge updates (scored every update), population 4, 1 judge agent


@pytest.fixture(scope="module")
def smoke_cfg():
    return load_config(REPO / "params.yaml", SMOKE)


@pytest.fixture(scope="module")
def inputs(smoke_cfg, tmp_path_factory):
    """data/experts/gridworld (random-policy demos), results/experts/gridworld/metrics.json (test: expert 2.0) and a
    linear reward saved where the EvIL target reads it (online@gridworld-evil's output), for seed 0."""
    root = tmp_path_factory.mktemp("shaping_inputs")
    spec = make_env_from_config(smoke_cfg.envs, "gridworld")
    base = spec.train_params
    one = jax.jit(lambda walls, k: rollout(spec.env, base.replace(walls=walls), random_act_fn(spec.env, base), k, 4))
    metrics = {"env": "gridworld", "seed": 0}
    for i, dyn in enumerate(("train", "val", "test")):
        params, expert = spec.params(dyn), 2.0 if dyn == "test" else 1.0
        meta = dict(env="gridworld", dynamics=dyn, env_params=env_params_to_dict(params), expert_return=expert, seed=0)
        for kind in ("demos", "heldout"):
            demos = one(params.walls, jax.random.PRNGKey(10 * i + (kind == "heldout")))
            save_demos(root / "data/experts/gridworld" / f"{dyn}_{kind}", demos, kind=kind, **meta)
        metrics[dyn] = {"expert_return": expert, "random_return": 0.0}
    save_json(root / "results/experts/gridworld/metrics.json", metrics)
    reward, params = linear_reward()
    save_reward(root / shaping.reward_stem(TARGET, 0), reward, params, env="gridworld")
    return root


def stand_in_curve(shaped, ppo, spec, env_params, reward_params, phi, key, num_updates, every, demos=None,
                   episodes=32, horizon=None):  # fmt: skip
    """`evil.shaping.learning_curve`'s signature and shapes without PPO (the stage's logic in seconds; the library's
    curve is tests/test_shaping.py's). Φ's output weights speed learning up (their sum s: r' learned 1 + max(s, 0)
    times as fast) and the recovered reward's score says so; the true return doubles under walls (the test
    dynamics, whose expert is 2.0), and each key adds its own small noise: equal curves mean equal keys."""
    chunks = num_updates // every
    t = jnp.arange(1, chunks + 1) / chunks
    s = jnp.sum(phi["params"]["Dense_1"]["kernel"])
    noise = 1e-3 * jax.random.uniform(key, (chunks,))
    walls = 1.0 + jnp.any(env_params.walls)
    scores = {
        "reward": -t * (1.0 + s),
        "true_return": -walls * (jnp.minimum(t * (1.0 + jnp.maximum(s, 0.0)), 1) + noise),
    }
    if demos is not None:
        scores["cross_entropy"] = jnp.full(chunks, 1.5)
    return scores, jnp.arange(1, chunks + 1) * every * ppo.steps_per_update


@pytest.fixture
def world(inputs, tmp_path, monkeypatch):
    shutil.copytree(inputs, tmp_path, dirs_exist_ok=True)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("EVIL_WORKERS", "1")
    monkeypatch.setattr(evil_shaping, "learning_curve", stand_in_curve)  # the search's curves
    monkeypatch.setattr(shaping, "learning_curve", stand_in_curve)  # the reported agents'
    return tmp_path


def read_curves(path: Path) -> list[dict]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_the_stage_writes_steps_ratios_curves_and_rows(world, smoke_cfg):
    shaping.run(TARGET, smoke_cfg, generations=2)
    out = Path("results/shaping") / TARGET
    m = load_json(out / "metrics.json")
    n, spu = smoke_cfg.transfer.gridworld.num_updates, judge_ppo(smoke_cfg, "gridworld").steps_per_update
    assert m["measure"] == "reward" and m["threshold"] == 0.9  # the recovered reward's own return, never the true
    assert (m["generations"], m["population"], m["num_updates"], m["every"]) == (2, 4, n, 1)
    assert m["curve_env_steps"] == n * spu
    seed = m["seed0"]
    assert len(seed["search"]["mean_area"]) == 2 and all(s > 0 for s in seed["search"]["fitness_std"])
    assert seed["search"]["mean_area"][1] < seed["search"]["mean_area"][0]  # the ES follows the reward's score
    for dyn in ("train", "test"):
        d = seed[dyn]
        assert d["steps_unshaped"] == n * spu  # Φ = 0: 0.9 first reached at the last point (t = 1)
        assert d["steps_shaped"] < d["steps_unshaped"] and d["ratio"] == pytest.approx(d["steps_shaped"] / (n * spu))
        assert d["final_unshaped"] == pytest.approx(1.0, abs=2e-3)  # normalised by that dynamics' own expert
    assert seed["test"]["steps_shaped"] == seed["train"]["steps_shaped"]
    rows = read_curves(out / "curves.csv")
    assert len(rows) == 2 * 2 * n and list(rows[0]) == ["seed", "dynamics", "shaping", "env_steps", "normalized_return"]
    pairs = {(r["dynamics"], r["shaping"]) for r in rows}
    assert pairs == {(d, s) for d in ("train", "test") for s in ("none", "evolved")}
    train_none = [r for r in rows if r["dynamics"] == "train" and r["shaping"] == "none"]
    assert [int(r["env_steps"]) for r in train_none] == [(i + 1) * spu for i in range(n)]
    assert float(train_none[-1]["normalized_return"]) == pytest.approx(seed["train"]["final_unshaped"])
    summary = load_json(out / "summary_rows.json")["rows"]
    variants = sorted((r["dynamics"], r["variant"]) for r in summary)
    assert variants == sorted((d, v) for d in ("train", "test") for v in ("shaped", "unshaped"))
    for r in summary:
        assert (r["stage"], r["env"], r["method"], r["seed"], r["cross_entropy"]) == (
            "shaping",
            "gridworld",
            "evil",
            0,
            1.5,
        )
        assert r["env_steps"] == seed[r["dynamics"]][f"steps_{r['variant']}"]
        assert r["normalized_return"] == pytest.approx(seed[r["dynamics"]][f"final_{r['variant']}"])
    assert not any(Path("checkpoints").rglob("*.npz"))  # nothing left to resume


def test_shaped_and_unshaped_agents_train_from_the_same_keys(world, smoke_cfg, monkeypatch):
    """With the search's result replaced by Φ = 0, r' is r: every curve and step count must agree to the bit."""
    monkeypatch.setattr(
        shaping, "search_phi", lambda search, g, key, where: (search.phi0, {"mean_area": [], "fitness_std": []})
    )
    shaping.run(TARGET, smoke_cfg, generations=1)
    rows = read_curves(Path("results/shaping") / TARGET / "curves.csv")
    for dyn in ("train", "test"):
        none, evolved = ([r["normalized_return"] for r in rows if r["dynamics"] == dyn and r["shaping"] == s]
                         for s in ("none", "evolved"))  # fmt: skip
        assert none == evolved
    m = load_json(Path("results/shaping") / TARGET / "metrics.json")["seed0"]
    assert m["train"]["ratio"] == 1.0 and m["train"]["steps_per_agent_shaped"] == m["train"]["steps_per_agent_unshaped"]


def test_a_missing_reward_is_refused_before_any_work_naming_the_file(world, capsys):
    (world / "data/online/gridworld-evil/seed0/reward.json").unlink()
    with pytest.raises(FileFormatError, match="data/online/gridworld-evil/seed0/reward.json"):
        shaping.check_inputs(TARGET, load_config(REPO / "params.yaml", SMOKE))
    with pytest.raises(SystemExit) as exc:
        shaping.main([TARGET, *SMOKE, "--params", str(REPO / "params.yaml")])
    assert exc.value.code == 2 and "seed0/reward.json: file not found" in capsys.readouterr().err
    assert not Path("results/shaping").exists()


def test_the_options_are_checked(world, capsys):
    with pytest.raises(SystemExit) as exc:
        shaping.main([TARGET, "--every", "6", *SMOKE, "--params", str(REPO / "params.yaml")])  # 5 updates at smoke
    assert exc.value.code == 2 and "--every 6 is longer than the curve" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        shaping.main([TARGET, "--generations", "0"])
    assert shaping.default_every(300) == 10 and shaping.default_every(5) == 1
    cfg = shaping.shaping_config(shaping.Run(CFG, 6, 10), "gridworld")
    assert (cfg.population, cfg.num_updates, cfg.measure) == (CFG.evil.gridworld.population, 300, "reward")
    cfg = shaping.shaping_config(shaping.Run(CFG, 4, 10, population=8, search_share=0.34), "gridworld")
    assert (cfg.population, cfg.num_updates) == (8, 102)  # the search's curves; the reported agents train 300
    with pytest.raises(SystemExit) as exc:
        shaping.main([TARGET, "--search-share", "1.5", *SMOKE, "--params", str(REPO / "params.yaml")])
    assert exc.value.code == 2 and "--search-share" in capsys.readouterr().err


def test_ratio():
    assert shaping.ratio(50.0, 100.0) == 0.5
    assert math.isnan(shaping.ratio(math.nan, 100.0)) and math.isnan(shaping.ratio(50.0, math.nan))


# ---------------------------------------------------------------------------------------------------- the claim


def metrics(train: list[tuple], test: list[tuple] | None = None, budget=1000) -> dict:
    """A metrics.json of seeds' (steps_shaped, steps_unshaped), None for never reached."""
    test = train if test is None else test
    m = {"threshold": 0.9, "curve_env_steps": budget}
    for i, (a, b) in enumerate(zip(train, test, strict=True)):
        m[f"seed{i}"] = {
            "train": {"steps_shaped": a[0], "steps_unshaped": a[1]},
            "test": {"steps_shaped": b[0], "steps_unshaped": b[1]},
        }
    return m


class Ev:
    def __init__(self, **by_target):
        self.by_target = by_target

    def metrics(self, stage, target):
        assert stage == "shaping"
        return self.by_target.get(target)


def test_the_claim_holds_fails_and_is_not_run():
    (claim_id, text, judge), *rest = SHAPING_CLAIMS
    assert claim_id == "shaping-cuts-steps" and not rest and judge is shaping_cuts_steps and "25 %" in text
    verdict, evidence = judge(Ev())
    assert verdict == NOT_RUN and "dvc repro shaping@gridworld-evil" in evidence
    cut = metrics([(500, 1000), (600, 1000), (700, 1000)], [(900, 1000)] * 3)
    verdict, evidence = judge(Ev(**{"gridworld-evil": cut}))
    assert verdict == HOLDS and "train mean ratio 0.600" in evidence and "test mean ratio 0.900" in evidence
    assert "gridworld-airl: not run" in evidence
    verdict, evidence = judge(Ev(**{"gridworld-evil": metrics([(800, 1000)] * 3), "gridworld-airl": cut}))
    assert verdict == FAILS and "gridworld-airl: train mean ratio 0.600" in evidence
    # Never reached by both: left out; by none at all: the claim fails, saying so.
    verdict, evidence = judge(Ev(**{"gridworld-evil": metrics([(None, None), (500, 1000)])}))
    assert verdict == HOLDS and "over 1 seeds" in evidence and "1 left out" in evidence
    verdict, evidence = judge(Ev(**{"gridworld-evil": metrics([(None, None)])}))
    assert verdict == FAILS and "no seed" in evidence


def test_the_rule_for_seeds_that_never_reach_the_threshold():
    assert seed_ratio({"steps_shaped": 300, "steps_unshaped": None}, 1000) == 0.3  # a cut, bounded above
    assert seed_ratio({"steps_shaped": None, "steps_unshaped": 300}, 1000) == NO_CUT
    assert math.isnan(seed_ratio({"steps_shaped": None, "steps_unshaped": None}, 1000))
    assert seed_ratio({"steps_shaped": 200, "steps_unshaped": 400}, 1000) == 0.5
