"""Fitness functions: CE of the trained policy on expert (s, a) under the mask, the L1 ablation, the registry, and
the continuous-only options (fixed-std Gaussian NLL, action MSE) on hand-made Gaussians."""

import distrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.fitness import (
    FITNESS_REGISTRY,
    action_mse,
    bc_cross_entropy,
    cross_entropy_fixed_std,
    cross_entropy_plus_l1,
    get_fitness,
    l1_norm,
    select_fitness,
    with_l1,
)
from evil.ppo import PPOConfig, init_agent, make_policy

CFG = PPOConfig(hidden=8, layers=1)
OBS_DIM, ACTIONS = 3, 4


def _setup():
    agent = init_agent(CFG, jax.random.PRNGKey(0), OBS_DIM, ACTIONS, True)
    policy = make_policy(CFG, ACTIONS, True)
    rng = np.random.default_rng(0)
    demos = dict(
        obs=jnp.asarray(rng.normal(size=(2, 5, OBS_DIM)), jnp.float32),
        actions=jnp.asarray(rng.integers(0, ACTIONS, size=(2, 5)), jnp.int32),
        mask=jnp.asarray([[True] * 5, [True, True, False, False, False]]),
    )
    return policy, agent, demos


def test_bc_cross_entropy_is_masked_mean_negative_log_likelihood():
    policy, agent, demos = _setup()
    genome = {"reward": {"w": jnp.ones(3)}}
    got = float(jax.jit(lambda a, d: bc_cross_entropy(policy, a, d, genome))(agent, demos))
    logp = [
        float(policy(agent, demos["obs"][i, t]).log_prob(demos["actions"][i, t]))
        for i in range(2)
        for t in range(5)
        if demos["mask"][i, t]
    ]
    np.testing.assert_allclose(got, -np.mean(logp), rtol=1e-5)
    # The policy head starts near uniform (output scale 0.01), so CE is close to log |A|.
    assert abs(got - np.log(ACTIONS)) < 0.05


def test_padding_does_not_count():
    policy, agent, demos = _setup()
    garbage = dict(demos, actions=demos["actions"].at[1, 2:].set(0), obs=demos["obs"].at[1, 2:].set(99.0))
    a = bc_cross_entropy(policy, agent, demos, None)
    b = bc_cross_entropy(policy, agent, garbage, None)
    assert float(a) == float(b)


def test_l1_variant_adds_lambda_times_reward_l1_only():
    policy, agent, demos = _setup()
    genome = {"reward": {"w": jnp.asarray([1.0, -2.0]), "b": jnp.asarray([0.5])}, "env": {"g": jnp.asarray(100.0)}}
    assert float(l1_norm(genome["reward"])) == 3.5
    ce = float(bc_cross_entropy(policy, agent, demos, genome))
    got = float(cross_entropy_plus_l1(0.1)(policy, agent, demos, genome))
    np.testing.assert_allclose(got, ce + 0.35, rtol=1e-6)


def test_registry_by_name():
    assert set(FITNESS_REGISTRY) == {
        "bc_cross_entropy",
        "cross_entropy_plus_l1",
        "cross_entropy_fixed_std",
        "action_mse",
    }
    assert get_fitness("bc_cross_entropy") is bc_cross_entropy
    policy, agent, demos = _setup()
    genome = {"reward": {"w": jnp.asarray([2.0])}}
    f = get_fitness("cross_entropy_plus_l1", lam=1.0)
    np.testing.assert_allclose(
        float(f(policy, agent, demos, genome)), float(bc_cross_entropy(policy, agent, demos, genome)) + 2.0, rtol=1e-6
    )
    with pytest.raises(ValueError, match="unknown fitness 'nope'.*bc_cross_entropy"):
        get_fitness("nope")
    with pytest.raises(ValueError, match="bad options"):
        get_fitness("cross_entropy_plus_l1", weight=1.0)


# --- continuous-only fitnesses on hand-made Gaussians ----------------------------------------------------------
def _gaussian_setup():
    """policy(agent, obs) = N(W·obs, diag exp(log_std)²) with a hand-picked W; 2 trajectories x 3 steps, 2-d actions."""
    policy = lambda agent, obs: distrax.MultivariateNormalDiag(agent["w"] @ obs, jnp.exp(agent["log_std"]))
    agent = {"w": jnp.asarray([[1.0, 0.0], [0.5, -1.0]]), "log_std": jnp.asarray([0.3, -0.2])}
    rng = np.random.default_rng(1)
    demos = dict(
        obs=jnp.asarray(rng.normal(size=(2, 3, 2)), jnp.float32),
        actions=jnp.asarray(rng.normal(size=(2, 3, 2)), jnp.float32),
        mask=jnp.asarray([[True, True, True], [True, False, False]]),
        log_std=jnp.asarray([-0.5, 0.1]),  # π₀'s, not the member's
    )
    return policy, agent, demos


def _valid(demos, agent):
    m = np.asarray(demos["mask"])
    obs, act = np.asarray(demos["obs"], np.float64)[m], np.asarray(demos["actions"], np.float64)[m]
    return obs @ np.asarray(agent["w"], np.float64).T, act


def test_fixed_std_cross_entropy_is_the_gaussian_nll_with_pi0s_std():
    policy, agent, demos = _gaussian_setup()
    mu, act = _valid(demos, agent)
    sigma = np.exp(np.asarray(demos["log_std"], np.float64))
    nll = 0.5 * (((act - mu) / sigma) ** 2).sum(-1) + np.log(sigma).sum() + np.log(2 * np.pi)  # d = 2
    got = float(jax.jit(lambda a, d: cross_entropy_fixed_std(policy, a, d, None))(agent, demos))
    np.testing.assert_allclose(got, nll.mean(), rtol=1e-6)
    # The member's own std does not enter; with the member's std equal to π₀'s it is the plain cross-entropy.
    wider = dict(agent, log_std=agent["log_std"] + 1.0)
    assert float(cross_entropy_fixed_std(policy, wider, demos, None)) == pytest.approx(got, rel=1e-6)
    same = dict(agent, log_std=demos["log_std"])
    np.testing.assert_allclose(got, float(bc_cross_entropy(policy, same, demos, None)), rtol=1e-6)
    assert float(bc_cross_entropy(policy, agent, demos, None)) != pytest.approx(got, rel=1e-3)
    with pytest.raises(ValueError, match="cross_entropy_fixed_std.*log_std"):
        cross_entropy_fixed_std(policy, agent, {k: v for k, v in demos.items() if k != "log_std"}, None)


def test_action_mse_is_the_masked_mean_squared_error_of_the_policy_mean():
    policy, agent, demos = _gaussian_setup()
    mu, act = _valid(demos, agent)
    got = float(jax.jit(lambda a, d: action_mse(policy, a, d, None))(agent, demos))
    np.testing.assert_allclose(got, ((mu - act) ** 2).mean(-1).mean(), rtol=1e-6)
    # Padding does not count; the std does not enter; vmappable over agents.
    garbage = dict(demos, actions=demos["actions"].at[1, 1:].set(99.0))
    assert float(action_mse(policy, agent, garbage, None)) == got
    assert float(action_mse(policy, dict(agent, log_std=agent["log_std"] * 0), demos, None)) == got
    agents = jax.tree.map(lambda x: jnp.stack([x, 2 * x]), agent)
    both = jax.vmap(lambda a: action_mse(policy, a, demos, None))(agents)
    np.testing.assert_allclose(float(both[0]), got, rtol=1e-6)


def test_continuous_only_fitnesses_refuse_discrete_policies_naming_the_option():
    policy, agent, demos = _setup()  # a categorical policy
    for name, fn in (("action_mse", action_mse), ("cross_entropy_fixed_std", cross_entropy_fixed_std)):
        with pytest.raises(ValueError, match=f"'{name}' needs continuous actions"):
            fn(policy, agent, dict(demos, log_std=jnp.zeros(1)), None)
        with pytest.raises(ValueError, match=f"'{name}' needs continuous actions"):
            select_fitness(name, discrete=True)


def test_select_fitness_by_config_name_with_the_l1_term_on_top():
    assert select_fitness("cross_entropy") is bc_cross_entropy
    assert select_fitness("action_mse") is action_mse
    policy, agent, demos = _gaussian_setup()
    genome = {"reward": {"w": jnp.asarray([2.0, -1.0])}}
    for name, base in (("cross_entropy_fixed_std", cross_entropy_fixed_std), ("action_mse", action_mse)):
        got = float(select_fitness(name, l1_lambda=0.5)(policy, agent, demos, genome))
        np.testing.assert_allclose(got, float(base(policy, agent, demos, genome)) + 1.5, rtol=1e-6)
    # The default CE + L1 is the historical `cross_entropy_plus_l1`, bit for bit.
    p, a, d = _setup()
    assert float(with_l1(bc_cross_entropy, 0.1)(p, a, d, genome)) == float(cross_entropy_plus_l1(0.1)(p, a, d, genome))
    with pytest.raises(ValueError, match="unknown fitness"):
        select_fitness("nope")
