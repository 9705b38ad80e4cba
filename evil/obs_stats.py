"""Observation statistics for PPO's input normalisation: running (Welford) or fixed from demonstrations."""

import flax
import jax
import jax.numpy as jnp


@flax.struct.dataclass
class RunningStats:
    """Running mean/variance of observations (parallel Welford update)."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array

    @classmethod
    def create(cls, obs_dim: int) -> "RunningStats":
        return cls(jnp.zeros(obs_dim), jnp.ones(obs_dim), jnp.asarray(1e-4))

    def update(self, batch: jax.Array) -> "RunningStats":
        batch = batch.reshape(-1, batch.shape[-1])
        b_mean, b_var, b_count = batch.mean(0), batch.var(0), batch.shape[0]
        delta, total = b_mean - self.mean, self.count + b_count
        mean = self.mean + delta * b_count / total
        m2 = self.var * self.count + b_var * b_count + delta**2 * self.count * b_count / total
        return RunningStats(mean, m2 / total, total)

    def normalize(self, obs: jax.Array) -> jax.Array:
        return jnp.clip((obs - self.mean) / jnp.sqrt(self.var + 1e-8), -10.0, 10.0)


def masked_stats(obs: jax.Array, mask: jax.Array) -> RunningStats:
    """Fixed statistics of the valid rows of `obs` [N, D] (`mask` [N]), e.g. of demonstrations."""
    w = mask.astype(jnp.float32)[:, None]
    count = jnp.maximum(w.sum(), 1.0)
    mean = (obs * w).sum(0) / count
    var = (((obs - mean) ** 2) * w).sum(0) / count
    return RunningStats(mean, var, count)
