"""EPIC and Pearson on cases whose answer is known (Gleave et al. 2021: EPIC is 0 for a positive rescaling plus
potential shaping, 1 for the negated reward)."""

from __future__ import annotations

import numpy as np
import pytest

from evil.reward_similarity import (
    canonicalize,
    epic_distance,
    epic_distance_state_only,
    pearson,
    pearson_distance,
)

S, A, GAMMA = 6, 3, 0.9


@pytest.fixture
def reward() -> np.ndarray:
    return np.random.default_rng(0).normal(size=(S, A, S))


def shaped(reward: np.ndarray, scale: float, phi: np.ndarray, gamma: float = GAMMA) -> np.ndarray:
    return scale * reward + gamma * phi[None, None, :] - phi[:, None, None]


@pytest.mark.parametrize("scale", [0.01, 1.0, 7.5])
def test_epic_is_zero_for_a_positive_rescaling_plus_potential_shaping(reward, scale):
    phi = np.random.default_rng(1).normal(scale=10.0, size=S)  # shaping far larger than the reward itself
    assert epic_distance(reward, shaped(reward, scale, phi), GAMMA) == pytest.approx(0.0, abs=1e-6)
    # The same with non-uniform state and action distributions: the invariance holds for any of them.
    ds, da = np.random.default_rng(2).uniform(0.1, 1.0, size=S), np.array([0.7, 0.2, 0.1])
    assert epic_distance(reward, shaped(reward, scale, phi), GAMMA, ds, da) == pytest.approx(0.0, abs=1e-6)


def test_shaping_alone_is_not_invisible_to_pearson(reward):
    # Why canonicalise at all: the raw rewards of the shaped case are far from perfectly correlated.
    phi = np.random.default_rng(1).normal(scale=10.0, size=S)
    assert pearson(reward, shaped(reward, 1.0, phi)) < 0.5


def test_epic_of_the_negated_reward_is_one(reward):
    assert epic_distance(reward, -reward, GAMMA) == pytest.approx(1.0, abs=1e-9)
    phi = np.random.default_rng(3).normal(size=S)
    assert epic_distance(reward, shaped(reward, -2.0, phi), GAMMA) == pytest.approx(1.0, abs=1e-6)


def test_epic_of_an_unrelated_reward_is_strictly_between(reward):
    other = np.random.default_rng(4).normal(size=(S, A, S))
    assert 0.5 < epic_distance(reward, other, GAMMA) < 0.9  # independent rewards: rho near 0, distance near 0.71


def test_canonical_reward_removes_shaping_exactly(reward):
    phi = np.arange(S, dtype=float)
    np.testing.assert_allclose(canonicalize(shaped(reward, 1.0, phi), GAMMA), canonicalize(reward, GAMMA), atol=1e-9)


def test_state_only_shortcut_equals_the_full_definition():
    rng = np.random.default_rng(5)
    r_a, r_b, ds = rng.normal(size=S), rng.normal(size=S), rng.uniform(0.1, 1.0, size=S)
    full_a, full_b = np.broadcast_to(r_a, (S, A, S)), np.broadcast_to(r_b, (S, A, S))
    for gamma in (0.0, 0.5, 0.99):
        assert epic_distance_state_only(r_a, r_b, ds) == pytest.approx(epic_distance(full_a, full_b, gamma, ds))


def test_pearson_weights_and_missing_values():
    x = np.array([0.0, 1.0, 2.0, 3.0, np.nan])
    assert pearson(x, 2 * x + 1) == pytest.approx(1.0)  # NaN entries are left out
    assert pearson(x, -x) == pytest.approx(-1.0)
    y = np.array([0.0, 1.0, 2.0, -30.0, 5.0])
    assert pearson(x, y) < 0  # the last pair dominates ...
    assert pearson(x, y, [1, 1, 1, 0, 1]) == pytest.approx(1.0)  # ... unless its weight is 0
    assert np.isnan(pearson(x, np.ones(5)))  # a constant reward has no correlation
    assert pearson_distance(x, 2 * x) == pytest.approx(0.0)
    with pytest.raises(ValueError, match="shape"):
        pearson(x, x[:3])
