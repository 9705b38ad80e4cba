"""AIRL: the generator improves on Gridworld, g orders the task's progress, and the env-step budget is exact."""

import evil  # noqa: F401, I001  (sets the safe XLA flags before jax is imported)

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil import oracles
from evil.baselines.airl import AIRLConfig, airl_reward_fn, env_steps_budget, g_network, make_airl, terminal_flags
from evil.demos import policy_act_fn, rollout
from evil.envs import gridworld, make_env
from evil.evaluate import episode_returns, random_act_fn
from evil.ppo import PPOConfig, make_policy, make_train

PPO = PPOConfig(num_envs=16, num_steps=32, lr=3e-3)


def test_airl_improves_gridworld_generator_and_g_orders_progress(gridworld_oracle_demos):
    """At ~180k env steps (default AIRLConfig) the generator goes from random (~0.6 of 2 goals) to ~1.4.

    What g can be asked to get right at this budget: Gridworld pays 1 on entering the next goal, and the goal's
    channel is cleared on entry, so a state-only g(s') cannot see "just arrived" — it can see the stage (goals
    found). The AIRL optimum is then a per-step cost that shrinks with each goal found (a living penalty, which
    is policy-equivalent to the sparse reward), and that is what it learns: g(stage 0) < g(stage 1) < g(both
    found). Goal-reaching transitions are exactly those whose s' has a higher stage than s, so on average they
    score above the others, but within a stage g need not rank them first (hence means, not a per-pair AUC).
    """
    spec = make_env("gridworld")
    params = spec.train_params
    demos = gridworld_oracle_demos(spec, jax.random.PRNGKey(0), 64)
    cfg = AIRLConfig(generator_reward="g", gp_weight=0.1)  # the named "g" variant with the R1 penalty
    g_params, agent, m = jax.jit(make_airl(cfg, PPO, spec))(jax.random.PRNGKey(1), demos, params)

    policy = make_policy(PPO, spec.action_dim, spec.discrete)
    evaluate = jax.jit(lambda k, act: episode_returns(spec.env, params, act, k, 500), static_argnums=1)
    final = float(evaluate(jax.random.PRNGKey(2), policy_act_fn(policy, agent)).mean())
    rand = float(evaluate(jax.random.PRNGKey(2), random_act_fn(spec.env, params)).mean())
    assert final > rand + 0.4, (final, rand)
    curve = np.asarray(m["policy_return"])
    assert curve[-10:].mean() > curve[:5].mean() + 0.3, curve
    assert int(m["env_steps"][-1]) == env_steps_budget(cfg, PPO, int(params.max_steps_in_episode))

    # g on fresh transitions from the oracle and from a random policy (both stages well covered).
    g = g_network(cfg, spec)
    rand_traj = jax.jit(lambda k: rollout(spec.env, params, random_act_fn(spec.env, params), k, 100))(
        jax.random.PRNGKey(4)
    )
    obs, act, nxt, rew = [], [], [], []
    for d in (gridworld_oracle_demos(spec, jax.random.PRNGKey(3), 100), rand_traj):
        o, a, n = d.flat()
        obs.append(o), act.append(a), nxt.append(n)
        rew.append(np.asarray(d.rewards)[np.asarray(d.mask)])
    obs, act, nxt, rew = (np.concatenate(x) for x in (obs, act, nxt, rew))
    values = np.asarray(jax.vmap(g, in_axes=(None, 0, 0, 0))(g_params, obs, act, nxt))
    stage = np.asarray(gridworld.decode_obs(jnp.asarray(nxt))["stage"])
    by_stage = [values[stage == s].mean() for s in range(3)]
    assert by_stage[0] < by_stage[1] < by_stage[2], by_stage
    assert values[rew > 0].mean() > values[rew == 0].mean() + 0.3, (values[rew > 0].mean(), values[rew == 0].mean())


def test_airl_budget_matches_simulated_steps_and_g_trains_a_fresh_ppo():
    """Continuous actions (Gaussian log π in the logit) on PointMass, a tiny run: the exact step count, per
    iteration, and the returned g wired into a fresh PPO as a reward (the transfer path)."""
    spec = make_env("pointmass")
    params = spec.train_params
    ppo = PPOConfig(num_envs=4, num_steps=8, num_minibatches=2, update_epochs=1, hidden=16)
    # The "f" generator reward (the "g" one runs in the Gridworld test): a second code path, one compile.
    cfg = AIRLConfig(
        iterations=3,
        episodes_per_iter=4,
        ppo_updates_per_iter=2,
        disc_steps=2,
        disc_batch_size=16,
        generator_reward="f",
    )
    demos = jax.jit(
        lambda k: rollout(spec.env, params, lambda k, o, s: oracles.pointmass_oracle_action(s, params), k, 8)
    )(jax.random.PRNGKey(0))
    horizon = int(params.max_steps_in_episode)
    per_iter = cfg.episodes_per_iter * horizon + cfg.ppo_updates_per_iter * ppo.steps_per_update
    g_params, _, m = jax.jit(make_airl(cfg, ppo, spec))(jax.random.PRNGKey(1), demos, params)
    np.testing.assert_array_equal(np.asarray(m["env_steps"]), per_iter * np.arange(1, cfg.iterations + 1))
    assert int(m["env_steps"][-1]) == env_steps_budget(cfg, ppo, horizon) == 3 * (4 * 20 + 2 * 32)
    for k in ("disc_loss", "gp", "g_expert", "g_policy", "policy_return"):
        assert np.all(np.isfinite(np.asarray(m[k]))), k
    train = jax.jit(make_train(ppo, spec.env, airl_reward_fn(cfg, spec), max_updates=2))
    _, pm = train(jax.random.PRNGKey(2), g_params, params, 2)
    assert np.all(np.isfinite(np.asarray(pm["mean_reward"])))


def test_airl_g_l1_shrinks_the_transferred_reward(gridworld_oracle_demos):
    """The `g_l1` option (EvIL's L1, for AIRL's g): the same short fit with the penalty ends with a g of a
    much smaller L1 norm, and reports that norm per iteration; Fu et al.'s form (0) reports none."""
    spec = make_env("gridworld")
    demos = gridworld_oracle_demos(spec, jax.random.PRNGKey(0), 16)
    base = dict(iterations=4, episodes_per_iter=4, ppo_updates_per_iter=1, disc_steps=25, layers=0)
    norms = {}
    for l1 in (0.0, 1.0):
        cfg = AIRLConfig(**base, g_l1=l1)
        g_params, _, m = jax.jit(make_airl(cfg, PPO, spec))(jax.random.PRNGKey(1), demos, spec.train_params)
        norms[l1] = sum(float(jnp.abs(x).sum()) for x in jax.tree.leaves(g_params))
        assert ("g_l1" in m) == (l1 > 0)
    assert norms[1.0] < 0.7 * norms[0.0], norms
    assert np.all(np.diff(np.asarray(m["g_l1"])) < 0), m["g_l1"]


def test_terminal_flags_mark_terminations_not_truncations():
    mask = np.array([[1, 1, 0, 0], [1, 1, 1, 1], [1, 0, 0, 0]], bool)
    expected = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0]], bool)
    np.testing.assert_array_equal(np.asarray(terminal_flags(mask)), expected)


def test_airl_config_rejects_bad_values():
    with pytest.raises(ValueError, match="generator_reward"):
        AIRLConfig(generator_reward="log_d")
    with pytest.raises(ValueError, match="reward_scale"):
        AIRLConfig(reward_scale=-1.0)
    with pytest.raises(ValueError, match="g_l1"):
        AIRLConfig(g_l1=-0.1)
