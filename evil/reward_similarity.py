"""How close a recovered reward is to the true one: Pearson correlation and the EPIC distance (Gleave et al.
2021, "Quantifying Differences in Reward Functions"), on tabular rewards. Pure numpy, so the dashboard can use it
without JAX.

EPIC canonicalises each reward, which removes potential shaping (gamma * phi(s') - phi(s)),
    C(R)(s, a, s') = R(s, a, s') + E[gamma R(s', A, S') - R(s, A, S') - gamma R(S, A, S')],  S, S' ~ D_S, A ~ D_A,
then takes the Pearson distance sqrt((1 - rho) / 2) of the canonical rewards over a coverage distribution D of
transitions. It is 0 for rewards equal up to a positive scale and shaping, 1 for R and -R, at most 1.
"""

from __future__ import annotations

import numpy as np


def _weights(values: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
    weights = np.ones(values.shape) if weights is None else np.broadcast_to(np.asarray(weights, float), values.shape)
    if (weights < 0).any():
        raise ValueError("weights must be non-negative")
    return weights


def pearson(x, y, weights=None) -> float:
    """Weighted Pearson correlation of x and y over the entries where both are finite; NaN when either is
    constant there (a constant reward has no direction to agree with)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.shape != y.shape:
        raise ValueError(f"x has shape {x.shape} but y {y.shape}")
    w = np.where(np.isfinite(x) & np.isfinite(y), _weights(x, weights), 0.0)
    total = w.sum()
    if total <= 0:
        return float("nan")
    x, y = np.where(w > 0, x, 0.0), np.where(w > 0, y, 0.0)
    dx, dy = x - (w * x).sum() / total, y - (w * y).sum() / total
    var_x, var_y = (w * dx * dx).sum(), (w * dy * dy).sum()
    # Relative tolerance: a map that is constant up to rounding is constant.
    scale_x, scale_y = (w * x * x).sum(), (w * y * y).sum()
    if var_x <= 1e-20 * max(scale_x, 1e-300) or var_y <= 1e-20 * max(scale_y, 1e-300):
        return float("nan")
    return float(np.clip((w * dx * dy).sum() / np.sqrt(var_x * var_y), -1.0, 1.0))


def pearson_distance(x, y, weights=None) -> float:
    """sqrt((1 - rho) / 2): 0 for perfectly correlated, 1 for perfectly anti-correlated; NaN where rho is."""
    return float(np.sqrt((1.0 - pearson(x, y, weights)) / 2.0))


def _distribution(dist, size: int, name: str) -> np.ndarray:
    dist = np.full(size, 1.0 / size) if dist is None else np.asarray(dist, float)
    if dist.shape != (size,) or (dist < 0).any() or dist.sum() <= 0:
        raise ValueError(f"{name} must be {size} non-negative numbers with a positive sum")
    return dist / dist.sum()


def canonicalize(reward, gamma: float, state_dist=None, action_dist=None) -> np.ndarray:
    """C(R) of a tabular reward[s, a, s'] (float[S, A, S]); state_dist over S, action_dist over A (default
    uniform)."""
    reward = np.asarray(reward, float)
    if reward.ndim != 3 or reward.shape[0] != reward.shape[2]:
        raise ValueError(f"reward must be float[S, A, S], found shape {reward.shape}")
    ds = _distribution(state_dist, reward.shape[0], "state_dist")
    da = _distribution(action_dist, reward.shape[1], "action_dist")
    mean_from = np.einsum("xak,a,k->x", reward, da, ds)  # E[R(x, A, S')] for every state x
    mean_all = float(ds @ mean_from)  # E[R(S, A, S')]
    return reward + gamma * mean_from[None, None, :] - mean_from[:, None, None] - gamma * mean_all


def epic_distance(reward_a, reward_b, gamma: float, state_dist=None, action_dist=None, coverage=None) -> float:
    """EPIC distance of two tabular rewards float[S, A, S]. coverage: weights float[S, A, S] of the transitions
    the distance is taken over (default: the product of state_dist, action_dist, state_dist)."""
    canon_a = canonicalize(reward_a, gamma, state_dist, action_dist)
    canon_b = canonicalize(reward_b, gamma, state_dist, action_dist)
    if coverage is None:
        ds = _distribution(state_dist, canon_a.shape[0], "state_dist")
        da = _distribution(action_dist, canon_a.shape[1], "action_dist")
        coverage = ds[:, None, None] * da[None, :, None] * ds[None, None, :]
    return pearson_distance(canon_a, canon_b, coverage)


def epic_distance_state_only(reward_a, reward_b, state_dist=None) -> float:
    """EPIC distance of two rewards of the next state only, R(s, a, s') = r(s'), with the default product
    coverage. Canonicalising r(s') leaves r(s') - E[r(S)] whatever gamma, so this is the Pearson distance of
    the two over state_dist (default uniform over the states where both are finite) — without the S x S tensor.
    """
    a, b = np.asarray(reward_a, float).ravel(), np.asarray(reward_b, float).ravel()
    weights = np.ones(a.shape) if state_dist is None else np.asarray(state_dist, float).ravel()
    return pearson_distance(a, b, weights)
