"""evil.es_signal: the ES gradient estimate recovers a known gradient when there is one, carries no signal when the
fitness is noise, shrinks like 1/sqrt(N) with the population then, and reads EvIL's real population fitness."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_es import bandit, cfg  # noqa: F401  (bandit is a fixture)

from evil.es import make_evil
from evil.es_signal import es_gradient, evil_fitness, gradient_signal

DIM = 400


def quadratic(a, c):
    """f(x) = sum a (x - c)^2 per member; its gradient at m is 2 a (m - c)."""
    return lambda key, pop: jnp.sum(a * (pop - c) ** 2, axis=-1)


def noise(key, pop):
    """A fitness that is noise: independent of the genome."""
    return jax.random.normal(key, pop.shape[:1])


@pytest.fixture(scope="module")
def problem():
    ka, kc, km = jax.random.split(jax.random.PRNGKey(0), 3)
    a = jax.random.uniform(ka, (DIM,), minval=0.5, maxval=2.0)
    c, m = jax.random.normal(kc, (DIM,)), jax.random.normal(km, (DIM,))
    return a, c, m, 2 * a * (m - c)


def test_a_large_population_recovers_a_known_gradient(problem):
    a, c, m, truth = problem
    s = jax.jit(lambda key: gradient_signal(quadratic(a, c), m, 0.01, key, 8192, truth=truth))(jax.random.PRNGKey(1))
    # Centered ranks keep the direction of a (locally linear) fitness; 8192 members in 400 dims leave little noise.
    assert s["cosine_truth_a"] > 0.9 and s["cosine_truth_b"] > 0.9, s
    assert s["cosine"] > 0.8, s  # two independent estimates agree


def test_a_noise_fitness_gives_uncorrelated_estimates_whose_norm_falls_like_one_over_sqrt_n(problem):
    m = problem[2]
    signal = jax.jit(lambda key, n: gradient_signal(noise, m, 0.1, key, n), static_argnums=1)
    keys = jax.random.split(jax.random.PRNGKey(2), 16)
    small = [signal(k, 64) for k in keys]
    large = [signal(k, 1024) for k in keys]
    cosines = np.array([s["cosine"] for s in small + large])
    # Independent directions in 400 dims: cosine ~ N(0, 1/400), sd 0.05; 0.25 is five sd.
    assert np.abs(cosines).max() < 0.25, cosines
    assert abs(cosines.mean()) < 0.05, cosines.mean()
    ratio = np.mean([s["norm_a"] for s in small]) / np.mean([s["norm_a"] for s in large])
    assert 3.0 < ratio < 5.3, ratio  # sqrt(1024 / 64) = 4


def test_the_estimate_is_open_es_s_own():
    """One population's estimate is what evosax's Open-ES computes from the same perturbations and fitness."""
    from evil.strategies import make_strategy

    dim, n, sigma = 5, 8, 0.3
    fit = quadratic(jnp.ones(dim), jnp.arange(dim, dtype=jnp.float32))
    es, params = make_strategy("open_es", n, jnp.zeros(dim), sigma, 1.0)
    state = es.init(jax.random.PRNGKey(0), jnp.full(dim, 0.5), params)
    pop, _ = es.ask(jax.random.PRNGKey(3), state, params)
    # evosax draws from the ask key directly: the same key gives the same perturbations here.
    g = es_gradient(fit, state.mean, sigma, jax.random.PRNGKey(3), None, n)
    z = (pop - state.mean) / sigma
    ranks = es.fitness_shaping_fn(pop, fit(None, pop), state, params)
    np.testing.assert_allclose(g, ranks @ z / (n * sigma), rtol=1e-5, atol=1e-6)


def test_odd_population_is_refused(problem):
    with pytest.raises(ValueError, match="must be even"):
        es_gradient(noise, problem[2], 0.1, jax.random.PRNGKey(0), jax.random.PRNGKey(1), 7)


def test_evil_fitness_is_the_population_fitness_evil_trains(bandit):  # noqa: F811
    """The flat-genome function scores a genome as EvIL's generation scores that member: the same genome, key and k,
    so equal up to float rounding (two separately compiled programs; on a Zen 2 host they differed by 1 ulp, while a
    wrong genome, key or k moves the fitness by far more than 1e-6)."""
    spec, demos = bandit
    c = cfg(population=4)
    evil = make_evil(c, spec, demos, diagnostics=False)
    state = evil.init(jax.random.PRNGKey(1))
    fitness, flat_mean = evil_fitness(evil, state, 2)
    genome = evil.mean_genome(state)
    shifted = jax.tree.map(lambda x: x + 0.05, genome)
    batch = jax.tree.map(lambda a, b: jnp.stack([a, b]), genome, shifted)
    key = jax.random.PRNGKey(7)
    want = evil.evaluate_population(state, batch, key, jnp.asarray(2, jnp.int32))[0]
    flat = jnp.stack([flat_mean, flat_mean + 0.05])
    np.testing.assert_allclose(jax.jit(fitness)(key, flat), want, rtol=1e-6, atol=0)
    assert not np.allclose(jax.jit(fitness)(jax.random.PRNGKey(8), flat), want, rtol=1e-6, atol=0)
    s = jax.jit(lambda k: gradient_signal(fitness, flat_mean, c.sigma, k, 8))(jax.random.PRNGKey(0))
    assert all(np.isfinite(float(v)) for v in s.values()) and float(s["norm_a"]) > 0
