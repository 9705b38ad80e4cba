"""Seeded dynamics families (evil.families) and the judge that runs over a whole family (evil.family_judge)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.envs import make_env
from evil.families import RANGE_KEYS, FamiliesConfig, draw_member, make_family, member_seeds, stack
from evil.family_judge import _trainer, evaluate_family, member_keys, reference_family, train_family
from evil.oracles import UNREACHABLE, bfs_distances
from evil.params import ConfigError, load_config
from evil.ppo import PPOConfig

FAMILIES = FamiliesConfig()


@pytest.mark.parametrize("env", ["gridworld", "reacher", "pointmass", "cartpole"])
def test_a_family_is_reproducible_from_its_seeds_and_its_halves_share_none(env):
    spec, fcfg = make_env(env), getattr(FAMILIES, env)
    val, test = make_family(spec, fcfg, "val"), make_family(spec, fcfg, "test")
    again = make_family(spec, fcfg, "test")
    assert [m.described for m in again.members] == [m.described for m in test.members]
    # A member is rebuilt from its seed alone, whatever the family around it.
    m = test.members[5]
    assert draw_member(spec, fcfg, m.seed).described == m.described
    assert not set(member_seeds(fcfg, "val")) & set(member_seeds(fcfg, "test"))
    assert len(val.members) == len(test.members) == fcfg.members >= 16
    # Members differ from each other and from the other half (a family, not one case repeated).
    described = [str(x.described) for x in (*val.members, *test.members)]
    assert len(set(described)) == len(described)


def test_gridworld_layouts_are_connected_and_keep_the_cells_the_env_needs():
    spec = make_env("gridworld")
    dense = dataclasses.replace(FAMILIES.gridworld, members=64, density_low=0.4, density_high=0.6)
    for m in make_family(spec, dense, "test").members:
        walls = np.asarray(m.params.walls)
        free = np.argwhere(~walls)
        assert len(free) >= 3 and walls.sum() == round(m.value * walls.size)
        d = np.asarray(bfs_distances(jnp.asarray(walls)))  # an independent check: BFS from every free cell
        assert all(d[r0, c0, r1, c1] < UNREACHABLE for r0, c0 in free for r1, c1 in free)
        assert 0.4 - 0.02 <= m.value <= 0.6 + 0.02


@pytest.mark.parametrize(("env", "checks"), list(RANGE_KEYS.items()))
def test_physics_lie_in_the_configured_range_and_reach_the_env(env, checks):
    spec, fcfg = make_env(env), getattr(FAMILIES, env)
    family = make_family(spec, dataclasses.replace(fcfg, members=64), "val")
    for name, (low, high) in checks.items():
        values = np.array([m.described[name] for m in family.members])
        lo, hi = getattr(fcfg, low), getattr(fcfg, high)
        assert values.min() >= lo and values.max() <= hi
        assert values.max() - values.min() > 0.5 * (hi - lo)  # spread over the range, not stuck at one end
        for m in family.members:  # what the simulator reads is what was drawn
            assert float(getattr(m.params, name)) == pytest.approx(m.described[name], rel=1e-6)
    if env == "reacher":  # log-uniform: as many members below the geometric middle as above it, roughly
        middle = np.sqrt(fcfg.torque_low * fcfg.torque_high)
        assert 16 <= (values < middle).sum() <= 48
    if env == "cartpole":  # the derived field the dynamics read follows the drawn length
        for m in family.members:
            assert float(m.params.polemass_length) == pytest.approx(float(m.params.masspole * m.params.length))


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("families.reacher.test_seed=10", "families.reacher.test_seed"),
        ("families.cartpole.gravity_low=30", "families.cartpole.gravity_high"),
        ("families.gridworld.density_high=0.95", "families.gridworld.density_high"),
        ("families.pointmass.members=0", "families.pointmass.members"),
    ],
)
def test_a_bad_family_config_is_refused_at_load_naming_the_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config("params.yaml", [override])


GRID_PPO = PPOConfig(num_envs=16, num_steps=32, num_minibatches=4, update_epochs=4, lr=0.003, gamma=0.9, hidden=64)


def test_the_family_judge_is_one_program_whose_members_match_judging_each_alone():
    spec = make_env("gridworld")
    fcfg = dataclasses.replace(FAMILIES.gridworld, members=3)
    family = make_family(spec, fcfg, "val")
    stacked, horizon = stack(family)
    key = jax.random.PRNGKey(0)
    agents = train_family(stacked, spec.env, None, None, GRID_PPO, 2, key, 2)
    returns, obs, mask = evaluate_family(spec, stacked, horizon, GRID_PPO, agents, key, 16)
    assert returns.shape == (3, 2) and obs.shape[:3] == (3, 2, horizon) and mask.shape == (3, 2, horizon)
    # Member 1 judged alone with the keys it gets in the family: the same agents (vmapping changes nothing).
    compiled = _trainer(GRID_PPO, spec.env, None, 2)
    alone = stack(dataclasses.replace(family, members=(family.members[1],)))[0]
    single = compiled(member_keys(key, 3, 2)[1:2], None, alone)
    for a, b in zip(jax.tree.leaves(single), jax.tree.leaves(agents), strict=True):
        np.testing.assert_allclose(np.asarray(a)[0], np.asarray(b)[1], rtol=1e-4, atol=1e-5)
    # Another family (other layouts) reuses the compiled program: env params are arguments, not constants.
    before = compiled._cache_size()
    train_family(stack(make_family(spec, fcfg, "test"))[0], spec.env, None, None, GRID_PPO, 2, key, 2)
    assert compiled._cache_size() == before


def test_references_the_oracle_beats_random_in_every_gridworld_member():
    spec = make_env("gridworld")
    family = make_family(spec, dataclasses.replace(FAMILIES.gridworld, members=6, density_high=0.5), "test")
    stacked, horizon = stack(family)
    random, oracle = reference_family(spec, stacked, horizon, jax.random.PRNGKey(1), 200)
    assert np.all(oracle == pytest.approx(2.0))  # both goals, every episode: every free cell is reachable
    assert np.all(random < oracle - 0.5)
    cartpole = make_env("cartpole")
    family = dataclasses.replace(FAMILIES.cartpole, members=2)
    _, none = reference_family(cartpole, *stack(make_family(cartpole, family, "val")), jax.random.PRNGKey(1), 4)
    assert np.isnan(none).all()  # no oracle for CartPole: the true-reward judge is its reference


def test_the_reacher_oracle_reaches_the_goal_at_every_torque_and_beats_random():
    spec = make_env("reacher")
    family = make_family(spec, dataclasses.replace(FAMILIES.reacher, members=4), "test")
    family = dataclasses.replace(family, members=(*family.members, draw_member(spec, FAMILIES.reacher, 1000)))
    stacked, horizon = stack(family)
    random, oracle = reference_family(spec, stacked, horizon, jax.random.PRNGKey(2), 200)
    # Reward exp(-d^2) per step over 200 steps: a random policy scores ~32; parked on the goal scores ~200.
    assert np.all(oracle > random + 90) and np.all(oracle > 120)
    # It lands on a reachable goal: the last fingertip position within 0.05 of it, from any start.
    from evil.demos import rollout
    from evil.envs.reacher import fingertip_xy, goal_xy
    from evil.reacher_oracle import reacher_oracle_act_fn

    params = spec.params("train").replace(torque_scale=0.5)
    traj = rollout(spec.env, params, reacher_oracle_act_fn(params), jax.random.PRNGKey(3), 64)
    last = np.asarray(traj.next_obs[:, -1])
    reachable = np.linalg.norm(goal_xy(last), axis=-1) < 1.9
    dist = np.linalg.norm(np.asarray(fingertip_xy(last) - goal_xy(last)), axis=-1)
    assert reachable.sum() > 20 and np.all(dist[reachable] < 0.05)
