"""Fitness health rules (evil.fitness_health) on hand-made fitness vectors and metric rows; the ES loop itself
is checked in tests/test_es.py (`test_*nonfinite*`, `test_*flat*`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.fitness_health import (
    FLAT_GENERATIONS,
    FitnessHealthError,
    check_rows,
    check_scores,
    count_nonfinite,
    finite_fitness,
)
from evil.schema import ConfigError

KNOBS = ("ppo.lr", "sigma", "reward.init_scale")


def test_finite_fitness_leaves_finite_values_bit_identical_and_ranks_nonfinite_strictly_last():
    rng = np.random.default_rng(0)
    clean = rng.normal(size=16).astype(np.float32)
    out = jax.jit(finite_fitness)(jnp.asarray(clean))
    assert out.dtype == jnp.float32 and int(count_nonfinite(jnp.asarray(clean))) == 0
    np.testing.assert_array_equal(np.asarray(out), clean)  # bit for bit: a healthy run is unchanged

    dirty = clean.copy()
    dirty[[1, 5, 9]] = [np.nan, np.inf, -np.inf]
    out = np.asarray(jax.jit(finite_fitness)(jnp.asarray(dirty)))
    ok = np.isfinite(dirty)
    assert int(count_nonfinite(jnp.asarray(dirty))) == 3 and np.isfinite(out).all()
    np.testing.assert_array_equal(out[ok], dirty[ok])
    worst = dirty[ok].max()
    assert (out[~ok] > worst).all() and (out[~ok] == np.nextafter(worst, np.float32(np.inf))).all()
    # Ranked last, by one float32 step: the scale of the fitness (its mean, the ES ranks) is not distorted.
    assert np.argsort(out, kind="stable")[-3:].tolist() == [1, 5, 9]


def test_finite_fitness_of_an_all_nonfinite_population_is_finite_and_counted():
    nan = jnp.full(8, jnp.nan)
    assert int(count_nonfinite(nan)) == 8 and np.isfinite(np.asarray(finite_fitness(nan))).all()
    big = jnp.asarray([np.finfo(np.float32).max, np.nan], jnp.float32)
    assert int(count_nonfinite(big)) == 1 and np.isfinite(np.asarray(finite_fitness(big))).all()


def rows_of(fitness: np.ndarray) -> dict:
    """Metric rows as the ES writes them, from a (generations, members) raw fitness."""
    fit = np.asarray(fitness, np.float32)  # the row keeps the fitness as trained, NaN included
    n = np.asarray(jax.vmap(count_nonfinite)(jnp.asarray(fit)))
    return dict(fitness=fit, fitness_min=fit.min(1), fitness_max=fit.max(1), nonfinite_members=n)


def test_some_nonfinite_members_pass_every_nonfinite_member_stops_naming_the_knobs():
    healthy = np.arange(24, dtype=np.float32).reshape(6, 4)
    some = healthy.copy()
    some[2, :3] = np.nan  # three of four diverged: still a signal
    rows = rows_of(some)
    assert rows["nonfinite_members"].tolist() == [0, 0, 3, 0, 0, 0]
    check_rows(rows, 0, 6, population=4)

    every = healthy.copy()
    every[3] = np.nan
    rows = rows_of(every)
    check_rows(rows, 0, 3, population=4)  # the chunk before it is fine
    with pytest.raises(FitnessHealthError, match="generation 3") as err:
        check_rows(rows, 2, 4, population=4, where="ES start 1")
    assert isinstance(err.value, ConfigError)  # the pipeline's config errors: a message, not a traceback
    assert str(err.value).startswith("ES start 1: ") and all(k in str(err.value) for k in KNOBS)


def test_a_flat_fitness_stops_after_FLAT_GENERATIONS_running_counted_across_chunks():
    assert FLAT_GENERATIONS == 3
    fitness = np.arange(32, dtype=np.float32).reshape(8, 4)
    fitness[[1, 2]] = np.log(4.0)  # two flat generations, then a healthy one: a passing state
    check_rows(rows_of(fitness), 0, 8, population=4)

    fitness[5:8] = np.log(4.0)  # generations 5, 6, 7 flat, the third in a later chunk than the first two
    rows = rows_of(fitness)
    check_rows(rows, 4, 7, population=4)
    with pytest.raises(FitnessHealthError, match=r"generations 5\.\.7") as err:
        check_rows(rows, 7, 8, population=4)
    assert all(k in str(err.value) for k in KNOBS) and "1.38629" in str(err.value)


def test_start_selection_refuses_when_no_start_scored_a_finite_fitness():
    check_scores(np.array([np.inf, 2.0]))
    with pytest.raises(FitnessHealthError, match="start selection") as err:
        check_scores(np.array([np.inf, np.inf]))
    assert all(k in str(err.value) for k in KNOBS)
