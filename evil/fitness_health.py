"""Fitness health in the ES loop: non-finite members counted as the worst, and a population that carries no
signal (every member non-finite, or every member's fitness equal for several generations) stopped with a message.

* In the compiled generation (`finite_fitness`, `count_nonfinite`): a member whose fitness is NaN or ±inf (its PPO
  diverged, or its reward overflowed) is ranked by the ES strictly last, one float32 step above the worst finite
  member, so the update stays finite and the rest of the population still steers it. Finite values pass through
  untouched, and the row keeps the fitness as trained (its NaN included) with the count in `nonfinite_members`: a
  healthy run's numbers are bit-identical to those of the loop without this step. (evosax's rank shaping already
  puts NaN last, but ±inf at its place: a -inf member would lead the update. This rule holds whatever the library.)
* On the host, after every chunk (`check_rows`, from `evil.runner`): a generation whose every member is
  non-finite, or `FLAT_GENERATIONS` consecutive generations whose fitness is one value for all members (the ES
  gradient is then nothing but rank noise), raise `FitnessHealthError` before the chunk's checkpoint is written,
  so the last good checkpoint stays. Start selection refuses starts that all scored non-finite (`check_scores`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from evil.schema import ConfigError

# Three: an exactly equal fitness across a whole population never happens by chance, but one or two such
# generations may be a passing state (the ES mean crossing a region where the reward saturates, left at the next
# draw); three running is a stuck run. Small enough to stop within a chunk or two at every scale (smoke runs 4
# generations) before the budget goes to rank noise. A rule on the data, not a config key.
FLAT_GENERATIONS = 3

KNOBS = (
    "the likely knobs are the evil config's ppo.lr, sigma and reward.init_scale (too large: PPO or the reward "
    "overflows; a far too small sigma or ppo.lr makes every member train the same agent)"
)


class FitnessHealthError(ConfigError):
    """The ES population's fitness carries no signal: every member non-finite, or one value for several
    generations. A config problem found at run time (its message names the likely keys), hence a ConfigError."""


def finite_fitness(fitness: jax.Array) -> jax.Array:
    """The fitness the ES ranks: a non-finite member set one float32 step above the worst finite one, finite ones
    untouched. Traced. With no finite member at all every entry is 0 (finite: the host stops the run)."""
    ok = jnp.isfinite(fitness)
    worst = jnp.max(jnp.where(ok, fitness, -jnp.inf))
    worst = jnp.where(jnp.any(ok), jnp.nextafter(worst, jnp.asarray(jnp.inf, worst.dtype)), 0.0)
    worst = jnp.minimum(worst, jnp.finfo(fitness.dtype).max)  # the worst finite member may be float32's max
    return jnp.where(ok, fitness, worst.astype(fitness.dtype))


def count_nonfinite(fitness: jax.Array) -> jax.Array:
    """How many members' fitness is NaN or ±inf (the row's `nonfinite_members`). Traced."""
    return jnp.sum(~jnp.isfinite(fitness)).astype(jnp.int32)


def check_rows(rows: dict[str, np.ndarray], begin: int, end: int, population: int, where: str = "") -> None:
    """Raise FitnessHealthError if a generation in [begin, end) has every member non-finite, or ends a run of
    `FLAT_GENERATIONS` flat generations (counted back over all rows before it: earlier chunks, a kept start's)."""
    prefix = f"{where}: " if where else ""
    nonfinite = np.asarray(rows["nonfinite_members"][:end])
    flat = np.asarray(rows["fitness_min"][:end]) == np.asarray(rows["fitness_max"][:end])
    run = 0
    for g in range(end):
        run = run + 1 if flat[g] else 0
        if g < begin:
            continue
        if nonfinite[g] >= population:
            raise FitnessHealthError(
                f"{prefix}generation {g}: the fitness of every one of the {population} ES members is non-finite "
                f"(NaN or inf): the inner loop diverged and the ES has nothing to learn from; {KNOBS}"
            )
        if run >= FLAT_GENERATIONS:
            value = float(rows["fitness_min"][g])
            raise FitnessHealthError(
                f"{prefix}generations {g - run + 1}..{g}: every one of the {population} ES members has the same "
                f"fitness ({value:.6g}) for {run} generations running: the ES gets no signal; {KNOBS}"
            )


def check_scores(scores: np.ndarray) -> None:
    """Start selection: raise FitnessHealthError when no start scored a finite fitness (else argmin would keep
    start 0 on nothing)."""
    if not np.isfinite(scores).any():
        raise FitnessHealthError(
            f"start selection: every ES start's fitness went non-finite (scores {np.asarray(scores).tolist()}); "
            f"there is no start to keep; {KNOBS}"
        )
