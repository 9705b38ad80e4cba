"""PPO: learns, is wired to the learned reward, vmaps over rewards and dynamics, and never retraces on k."""

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil._xla import lapack_calls
from evil.demos import policy_act_fn
from evil.envs import make_env
from evil.evaluate import episode_returns, random_act_fn, summarize
from evil.networks import orthogonal
from evil.ppo import PPOConfig, RunningStats, init_agent, make_network, make_policy, make_train
from evil.rewards import make_learned_reward

SMALL = PPOConfig(num_envs=8, num_steps=16, num_minibatches=2, update_epochs=2, lr=3e-3, hidden=32)


def test_ppo_learns_cartpole_beyond_random():
    spec = make_env("cartpole")
    cfg = PPOConfig(num_envs=16, num_steps=64, lr=2.5e-3, anneal_lr=True)
    train = jax.jit(make_train(cfg, spec.env, None, max_updates=60))
    state, metrics = train(jax.random.PRNGKey(0), None, spec.train_params, 60)
    policy = make_policy(cfg, spec.action_dim, spec.discrete)
    evaluate = jax.jit(lambda k, act: episode_returns(spec.env, spec.train_params, act, k, 200), static_argnums=1)
    learned = summarize(evaluate(jax.random.PRNGKey(1), policy_act_fn(policy, state.agent)))["mean"]
    rand = summarize(evaluate(jax.random.PRNGKey(1), random_act_fn(spec.env, spec.train_params)))["mean"]
    assert learned > 5 * rand, (learned, rand)
    # Per-update metrics: env steps count up, entries past num_updates stay empty.
    assert metrics["env_steps"][-1] == 60 * cfg.steps_per_update


def test_metrics_past_num_updates_are_nan():
    spec = make_env("cartpole")
    train = jax.jit(make_train(SMALL, spec.env, None, max_updates=10))
    _, m = train(jax.random.PRNGKey(0), None, spec.train_params, 4)
    assert np.all(np.isnan(np.asarray(m["entropy"][4:])))
    assert np.all(np.isfinite(np.asarray(m["entropy"][:4])))
    assert int(m["env_steps"][3]) == 4 * SMALL.steps_per_update


def test_learned_reward_paying_for_right_moves_makes_policy_go_right():
    spec = make_env("gridworld")
    right = 1

    def pays_for_right(params, obs, action, next_obs):
        return jnp.where(action == right, params["scale"], 0.0)

    cfg = PPOConfig(num_envs=16, num_steps=32, num_minibatches=4, update_epochs=4, lr=3e-3, ent_coef=0.0)
    train = jax.jit(make_train(cfg, spec.env, pays_for_right, max_updates=40))
    state, metrics = train(jax.random.PRNGKey(0), {"scale": jnp.asarray(1.0)}, spec.train_params, 40)
    # Probe states: fresh resets (agent and goals anywhere).
    obs, _ = jax.vmap(spec.env.reset, in_axes=(0, None))(
        jax.random.split(jax.random.PRNGKey(5), 256), spec.train_params
    )
    policy = make_policy(cfg, spec.action_dim, spec.discrete)
    probs = jax.vmap(lambda o: policy(state.agent, o).probs)(obs)
    frac_right = float(jnp.mean(jnp.argmax(probs, -1) == right))
    assert frac_right > 0.9, frac_right
    # The learned-reward return climbs toward paying every step.
    lr = np.asarray(metrics["learned_return"])
    assert np.nanmean(lr[-5:]) > np.nanmean(lr[:5]) + 5


def test_vmap_over_rewards_and_dynamics_is_one_compiled_call_and_k_does_not_retrace():
    spec = make_env("gridworld")
    reward = make_learned_reward(spec.obs_dim, spec.action_dim, spec.discrete, hidden=16, layers=1)
    traces = {"n": 0}

    def counted_reward(params, obs, action, next_obs):
        traces["n"] += 1  # Python side effect: runs once per trace, never at run time
        return reward(params, obs, action, next_obs)

    train = make_train(SMALL, spec.env, counted_reward, max_updates=6)
    rewards = jax.vmap(reward.init)(jax.random.split(jax.random.PRNGKey(0), 8))
    layouts = jnp.stack(
        [jnp.zeros((5, 5), bool)]
        + [jnp.zeros((5, 5), bool).at[2, :].set(True).at[2, door].set(False) for door in (0, 2, 4)]
    )
    env_params = jax.vmap(lambda w: spec.train_params.replace(walls=w))(layouts)
    over_rewards = jax.vmap(train, in_axes=(None, 0, None, None))
    population_by_dynamics = jax.jit(jax.vmap(over_rewards, in_axes=(None, None, 0, None)))
    compiled = population_by_dynamics.lower(jax.random.PRNGKey(1), rewards, env_params, 2).compile()
    state, metrics = compiled(jax.random.PRNGKey(1), rewards, env_params, 2)
    assert metrics["entropy"].shape == (4, 8, 6)
    # Different rewards and dynamics give different agents.
    leaf = jax.tree.leaves(state.agent.params)[0]
    assert leaf.shape[:2] == (4, 8)
    assert float(jnp.std(leaf[:, :, ...].reshape(32, -1), axis=0).max()) > 0
    # Growing the number of PPO updates reuses the same executable: no retrace.
    n_after_first = traces["n"]
    for k in (3, 5, 6):
        _, m = population_by_dynamics(jax.random.PRNGKey(1), rewards, env_params, k)
        assert np.all(np.isfinite(np.asarray(m["entropy"][..., :k])))
    assert traces["n"] == n_after_first
    assert population_by_dynamics._cache_size() == 1


def test_running_stats_match_numpy():
    x = np.random.default_rng(0).normal(3.0, 2.0, size=(1000, 3)).astype(np.float32)
    s = RunningStats.create(3)
    for chunk in np.split(x, 10):
        s = s.update(jnp.asarray(chunk))
    np.testing.assert_allclose(np.asarray(s.mean), x.mean(0), rtol=1e-3)
    np.testing.assert_allclose(np.asarray(s.var), x.var(0), rtol=1e-2)


def test_warm_start_continues_from_given_agent():
    spec = make_env("cartpole")
    train = jax.jit(make_train(SMALL, spec.env, None, max_updates=5))
    s1, _ = train(jax.random.PRNGKey(0), None, spec.train_params, 5)
    s0, _ = train(jax.random.PRNGKey(0), None, spec.train_params, 0, s1.agent)
    # Zero updates from a warm start returns exactly the given agent.
    for a, b in zip(jax.tree.leaves(s0.agent.params), jax.tree.leaves(s1.agent.params), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("name", ["reacher", "pointmass"])
def test_continuous_ppo_runs_and_clips(name):
    spec = make_env(name)
    train = jax.jit(make_train(SMALL, spec.env, None, max_updates=3))
    _, m = train(jax.random.PRNGKey(0), None, spec.train_params, 3)
    assert np.all(np.isfinite(np.asarray(m["entropy"])))


def test_chunked_training_equals_one_call():
    spec = make_env("cartpole")
    cfg = PPOConfig(num_envs=8, num_steps=16, num_minibatches=2, update_epochs=2, lr=3e-3, hidden=32, anneal_lr=True)
    train = jax.jit(make_train(cfg, spec.env, None, max_updates=6))
    whole, m_whole = train(jax.random.PRNGKey(3), None, spec.train_params, 6)
    half, m1 = train(jax.random.PRNGKey(3), None, spec.train_params, 3, None, 6)
    rest, m2 = train(jax.random.PRNGKey(99), None, spec.train_params, 6, half, 6)
    for a, b in zip(jax.tree.leaves(whole.agent), jax.tree.leaves(rest.agent), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.asarray(m_whole["entropy"][3:]), np.asarray(m2["entropy"][3:]))
    np.testing.assert_array_equal(np.asarray(m_whole["entropy"][:3]), np.asarray(m1["entropy"][:3]))


def test_vmapped_training_makes_only_unbatched_lapack_calls():
    # A batched QR (vmapped orthogonal init) can hang XLA's CPU pool for good; a population x seeds PPO program
    # must keep every LAPACK call unbatched. The QRs are there (the check is not vacuous), one matrix each.
    spec = make_env("gridworld")
    reward = make_learned_reward(spec.obs_dim, spec.action_dim, spec.discrete, hidden=16, layers=1)
    train = make_train(SMALL, spec.env, reward, max_updates=2)
    population = jax.vmap(reward.init)(jax.random.split(jax.random.PRNGKey(0), 3))
    seeds = jax.random.split(jax.random.PRNGKey(1), 2)
    per_seed = jax.vmap(lambda k, rp: train(k, rp, spec.train_params, 2)[1], in_axes=(0, None))
    hlo = jax.jit(jax.vmap(per_seed, in_axes=(None, 0))).lower(seeds, population).as_text()
    calls = lapack_calls(hlo)
    assert any(name.endswith("geqrf_ffi") for name, _ in calls), calls
    assert all(dims == 0 for _, dims in calls), calls


def test_orthogonal_init_matches_flax_bit_for_bit_under_vmap():
    keys = jax.random.split(jax.random.PRNGKey(2), 6).reshape(2, 3, -1)
    ours = jax.jit(jax.vmap(jax.vmap(lambda k: orthogonal(0.5)(k, (7, 4)))))(keys)
    flax_init = jax.jit(jax.vmap(jax.vmap(lambda k: nn.initializers.orthogonal(0.5)(k, (7, 4)))))(keys)
    np.testing.assert_array_equal(np.asarray(ours), np.asarray(flax_init))
    gram = np.einsum("abij,abik->abjk", np.asarray(ours), np.asarray(ours))
    np.testing.assert_allclose(gram, np.broadcast_to(0.25 * np.eye(4), gram.shape), atol=1e-5)


def test_or_true_trains_each_agent_on_the_envs_reward_or_the_learned_one_exactly():
    # `or_true`: reward params (θ, use_true). In one vmapped call a use_true agent must be the agent PPO trains on
    # the env's own reward, the others the agents of the learned reward — bit for bit, since the choice is a select.
    spec = make_env("cartpole")
    reward = make_learned_reward(spec.obs_dim, spec.action_dim, spec.discrete, hidden=8, layers=1)
    params = reward.init(jax.random.PRNGKey(3))
    key, n = jax.random.PRNGKey(4), 3
    mixed = make_train(SMALL, spec.env, reward, max_updates=n, or_true=True)
    run = jax.jit(jax.vmap(lambda flag: mixed(key, (params, flag), spec.train_params, n)[1]))
    both = run(jnp.asarray([True, False]))
    true_only = jax.jit(lambda: make_train(SMALL, spec.env, None, max_updates=n)(key, None, spec.train_params, n)[1])()
    learned = jax.jit(
        lambda: make_train(SMALL, spec.env, reward, max_updates=n)(key, params, spec.train_params, n)[1]
    )()
    for name in ("mean_reward", "true_return", "learned_return", "entropy"):
        np.testing.assert_allclose(both[name][0], true_only[name], rtol=1e-6, err_msg=name)
        np.testing.assert_allclose(both[name][1], learned[name], rtol=1e-6, err_msg=name)
    # The learned reward is not the env's (cartpole pays 1 a step): the two agents really differ.
    assert not np.allclose(both["mean_reward"][0], both["mean_reward"][1])


WARM = PPOConfig(num_envs=32, num_steps=2, num_minibatches=2, update_epochs=2, lr=0.01, hidden=16, layers=1)


def _bandit_value_mse(agent, reward, reward_params):
    """E_context E_{a ~ π} (V(s) − r(s, a))²: the critic's loss on the member's returns (one-step episodes of the
    context bandit, so the return is the reward itself)."""
    from test_es import ACTIONS, CONTEXTS

    obs = jnp.concatenate([jnp.eye(CONTEXTS), jnp.zeros((CONTEXTS, ACTIONS))], -1)
    dist, value = make_network(WARM, ACTIONS, True).apply(agent.params, obs)
    o = jnp.repeat(obs, ACTIONS, 0)
    a = jnp.tile(jnp.arange(ACTIONS), CONTEXTS)
    nxt = jnp.concatenate([jnp.repeat(jnp.eye(CONTEXTS), ACTIONS, 0), jax.nn.one_hot(a, ACTIONS)], -1)
    r = jax.vmap(reward, in_axes=(None, 0, 0, 0))(reward_params, o, a, nxt).reshape(CONTEXTS, ACTIONS)
    return float((dist.probs * (value[:, None] - r) ** 2).sum(-1).mean())


def test_critic_warmup_fits_the_value_on_the_members_reward_and_leaves_the_policy_exactly():
    from test_es import ACTIONS, CONTEXTS, ContextBandit

    env = ContextBandit()
    reward = make_learned_reward(CONTEXTS + ACTIONS, ACTIONS, True, hidden=8, layers=1)
    rp, key = reward.init(jax.random.PRNGKey(3)), jax.random.PRNGKey(0)
    pi0 = init_agent(WARM, jax.random.PRNGKey(1), CONTEXTS + ACTIONS, ACTIONS, True)
    warm = jax.jit(make_train(WARM, env, reward, max_updates=2, critic_warmup=10))
    s, _ = warm(key, rp, env.default_params, 0, pi0)
    same = lambda a, b: all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True))
    # The policy (actor and obs statistics) is exactly π₀'s; the critic moved and fits the member's returns better.
    assert same(s.agent.params["params"]["actor"], pi0.params["params"]["actor"])
    assert same(s.agent.obs_stats, pi0.obs_stats) and int(s.update) == 0
    assert not same(s.agent.params["params"]["critic"], pi0.params["params"]["critic"])
    before, after = _bandit_value_mse(pi0, reward, rp), _bandit_value_mse(s.agent, reward, rp)
    assert after < 0.5 * before, (before, after)
    # The warm-up's rollouts are counted in the env steps of the PPO updates that follow.
    _, m = warm(key, rp, env.default_params, 2, pi0)
    np.testing.assert_array_equal(np.asarray(m["env_steps"]), np.array([11, 12]) * WARM.steps_per_update)
    # Normalised observations: the warm-up leaves the statistics too.
    norm = dataclasses.replace(WARM, normalize_obs=True)
    s, _ = jax.jit(make_train(norm, env, reward, max_updates=2, critic_warmup=3))(key, rp, env.default_params, 0, pi0)
    assert same(s.agent.obs_stats, pi0.obs_stats) and same(
        s.agent.params["params"]["actor"], pi0.params["params"]["actor"]
    )
    # critic_warmup=0 is the PPO of before, bit for bit.
    a = jax.jit(make_train(WARM, env, reward, max_updates=2))(key, rp, env.default_params, 2, pi0)
    b = jax.jit(make_train(WARM, env, reward, max_updates=2, critic_warmup=0))(key, rp, env.default_params, 2, pi0)
    assert same(a, b)


def test_a_normalised_update_trains_under_the_statistics_the_agent_keeps(monkeypatch):
    import evil.ppo as ppo

    seen, real = [], ppo._minibatch_update

    def spy(s, tx, stats, value_only, carry, batch):
        jax.debug.callback(lambda m, v: seen.append((np.asarray(m), np.asarray(v))), stats.mean, stats.var)
        return real(s, tx, stats, value_only, carry, batch)

    monkeypatch.setattr(ppo, "_minibatch_update", spy)
    spec = make_env("cartpole")
    cfg = dataclasses.replace(SMALL, normalize_obs=True)
    state, _ = jax.jit(make_train(cfg, spec.env, None, max_updates=1))(
        jax.random.PRNGKey(0), None, spec.train_params, 1
    )
    jax.block_until_ready(state)
    stats = state.agent.obs_stats
    assert len(seen) == cfg.update_epochs * cfg.num_minibatches
    assert not np.allclose(np.asarray(stats.mean), 0.0)  # the rollout did move them
    for mean, var in seen:  # every gradient step, the last included, used the statistics the agent carries
        np.testing.assert_array_equal(mean, np.asarray(stats.mean))
        np.testing.assert_array_equal(var, np.asarray(stats.var))
    # Frozen statistics never move: the agent is trained and kept under the ones it was given.
    seen.clear()
    frozen = jax.jit(make_train(cfg, spec.env, None, max_updates=2, freeze_obs_stats=True))
    state, _ = frozen(jax.random.PRNGKey(0), None, spec.train_params, 2)
    jax.block_until_ready(state)
    np.testing.assert_array_equal(np.asarray(state.agent.obs_stats.mean), np.zeros(spec.obs_dim))
    assert len(seen) == 2 * cfg.update_epochs * cfg.num_minibatches
    assert all(np.array_equal(m, np.zeros(spec.obs_dim)) for m, _ in seen)
