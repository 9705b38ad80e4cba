"""How much signal an ES gradient estimate carries: two independent estimates at one fixed ES mean, compared.

The paper blames "full training" failing on vanishing meta-gradients. Whether that is what happens can be measured
without a truth: at a fixed mean, draw two independent antithetic populations, estimate the gradient from each the
way Open-ES does (`es_gradient`: centered-rank fitness times the perturbations, over N sigma; evosax's
`Open_ES._tell`), and compare them (`gradient_signal`). Two estimates of the same gradient agree (cosine near 1)
when the signal dominates; when the fitness is noise in the genome, or flat, they are uncorrelated (cosine near 0,
spread 1/sqrt(dim)). Under centered ranks the norm says little: the shaped fitness has a fixed spread, so for a
noise fitness |g| is about sqrt(dim / (12 N)) / sigma whatever the raw fitness's scale, and a vanishing gradient
shows as a cosine falling to 0, not as a falling norm.

`evil_fitness(evil, state, num_inner)` turns an EvIL run's population fitness (members trained from its π₀ for
`num_inner` PPO updates, scored on the demos) into the flat-genome function these take, so the signal is measured
as a function of k and of the population size on the real objective. Pure: everything here is jittable.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from evosax.core.fitness_shaping import centered_rank_fitness_shaping_fn
from jax.flatten_util import ravel_pytree

# (key, population [N, dim]) -> fitness [N]; lower is better (evosax minimises, as EvIL's cross-entropy).
FlatFitness = Callable[[jax.Array, jax.Array], jax.Array]


def es_gradient(fitness: FlatFitness, mean: jax.Array, sigma: float, ask_key, fitness_key, population: int):
    """Open-ES's gradient estimate at `mean` from one antithetic population of `population` members (even):
    g = shaped(f) . z / (N sigma), f shaped into centered ranks. Points uphill (where the fitness grows)."""
    if population % 2:
        raise ValueError(f"population must be even (antithetic pairs), got {population}")
    half = jax.random.normal(ask_key, (population // 2, mean.shape[0]), mean.dtype)
    z = jnp.concatenate([half, -half])
    f = fitness(fitness_key, mean + sigma * z)
    shaped = centered_rank_fitness_shaping_fn(None, f, None, None)
    return shaped @ z / (population * sigma)


def _cosine(a, b):
    return a @ b / (jnp.linalg.norm(a) * jnp.linalg.norm(b) + 1e-30)


def gradient_signal(
    fitness: FlatFitness,
    mean: jax.Array,
    sigma: float,
    key: jax.Array,
    population: int,
    shared_fitness_key: bool = False,
    truth: jax.Array | None = None,
) -> dict:
    """Two independent estimates at `mean`: their norms and the cosine between them (and each one's cosine with a
    known gradient `truth`, where there is one). With `shared_fitness_key` both populations are scored with one key
    (as EvIL's members share a generation's training key), so noise common to that key shows up as agreement; by
    default each has its own, and the cosine measures the signal of the expected fitness."""
    k_a, k_b, k_fa, k_fb = jax.random.split(key, 4)
    k_fb = k_fa if shared_fitness_key else k_fb
    g_a = es_gradient(fitness, mean, sigma, k_a, k_fa, population)
    g_b = es_gradient(fitness, mean, sigma, k_b, k_fb, population)
    out = {"norm_a": jnp.linalg.norm(g_a), "norm_b": jnp.linalg.norm(g_b), "cosine": _cosine(g_a, g_b)}
    if truth is not None:
        out["cosine_truth_a"], out["cosine_truth_b"] = _cosine(g_a, truth), _cosine(g_b, truth)
    return out


def evil_fitness(evil, state, num_inner) -> tuple[FlatFitness, jax.Array]:
    """(fitness over flat genomes, the ES mean as a flat genome) of an EvIL run at `state`: every member trains
    from the state's π₀ for `num_inner` PPO updates with the fitness key as its training key (shared by the
    population, as in a generation) and is scored by EvIL's fitness on its demos. Non-finite fitness counts as
    worst, as the ES ranks it."""
    flat_mean, unravel = ravel_pytree(evil.mean_genome(state))

    def fitness(key, flat_population):
        genomes = jax.vmap(unravel)(flat_population)
        f = evil.evaluate_population(state, genomes, key, jnp.asarray(num_inner, jnp.int32))[0]
        return jnp.where(jnp.isfinite(f), f, jnp.finfo(f.dtype).max)

    return fitness, flat_mean
