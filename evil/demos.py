"""Expert demonstrations: the `Demonstrations` type, rollouts, expert training, and validated save/load.

Layout (N trajectories, horizon T; every array is indexed `[trajectory, time, ...]`):

| field      | shape / dtype                                   | meaning                                           |
|------------|-------------------------------------------------|---------------------------------------------------|
| `obs`      | `[N, T, obs_dim]` float32                       | observation at step t                             |
| `actions`  | `[N, T]` int32 (discrete) / `[N, T, A]` float32 | the sampled action (continuous: before clipping)  |
| `next_obs` | `[N, T, obs_dim]` float32                       | the real next observation (final one at the end)  |
| `rewards`  | `[N, T]` float32                                | the environment's true reward                     |
| `mask`     | `[N, T]` bool                                   | True while step t belongs to the first episode    |

Each trajectory is the *first* episode of a fresh environment; steps after it ends are padding (`mask` False,
values zero). Demonstrations sample the expert's stochastic policy. On disk: `<name>.npz` (no pickles) plus
`<name>.json` metadata (schema version, env, dynamics, env params, expert return, seed, shapes).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from evil.demo_checks import FIELDS, SCHEMA_VERSION, check_arrays, check_expected, check_meta
from evil.io import load_json, load_npz, save_json, save_npz


@struct.dataclass
class Demonstrations:
    """A pytree (jit/vmap-able); metadata rides along as static JSON text so it stays hashable."""

    obs: Any
    actions: Any
    next_obs: Any
    rewards: Any
    mask: Any
    meta_json: str = struct.field(pytree_node=False, default="{}")

    @classmethod
    def create(cls, meta: dict | None = None, **arrays) -> Demonstrations:
        return cls(**arrays, meta_json=json.dumps(meta or {}, sort_keys=True))

    @property
    def meta(self) -> dict:
        return json.loads(self.meta_json)

    @property
    def num_trajectories(self) -> int:
        return int(self.obs.shape[0])

    @property
    def horizon(self) -> int:
        return int(self.obs.shape[1])

    @property
    def discrete(self) -> bool:
        return self.actions.ndim == 2

    @property
    def returns(self) -> np.ndarray:
        return np.asarray((self.rewards * self.mask).sum(axis=1))

    @property
    def lengths(self) -> np.ndarray:
        return np.asarray(self.mask.sum(axis=1))

    def arrays(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in FIELDS}

    def subset(self, n: int) -> Demonstrations:
        return Demonstrations.create(
            {**self.meta, "num_trajectories": n}, **{k: v[:n] for k, v in self.arrays().items()}
        )

    def flat(self) -> tuple[Any, Any, Any]:
        """Valid (obs, action, next_obs) pairs, flattened over trajectories and time (host-side)."""
        m = np.asarray(self.mask).reshape(-1)
        obs = np.asarray(self.obs).reshape((-1,) + self.obs.shape[2:])[m]
        act = np.asarray(self.actions).reshape((-1,) + self.actions.shape[2:])[m]
        nxt = np.asarray(self.next_obs).reshape((-1,) + self.next_obs.shape[2:])[m]
        return obs, act, nxt


def rollout(env, env_params, act_fn, key, num_episodes: int, horizon: int | None = None) -> Demonstrations:
    """Roll out `act_fn(key, obs, env_state) -> action` for the first episode of `num_episodes` fresh envs.

    Pure and jittable (the env, `act_fn` and the sizes are static). The action stored is what `act_fn`
    returned; the environment receives it clipped to [-1, 1] for continuous actions.
    """
    from evil.ppo import env_action_info, to_env_action

    _, discrete = env_action_info(env, env_params)
    horizon = int(horizon or env_params.max_steps_in_episode)

    def one(key):
        k_reset, k_run = jax.random.split(key)
        obs, state = env.reset(k_reset, env_params)

        def step(carry, key):
            obs, state, alive = carry
            k_act, k_step = jax.random.split(key)
            action = act_fn(k_act, obs, state)
            obs2, state2, reward, term, trunc, info = env.step(
                k_step, state, to_env_action(action, discrete), env_params
            )
            done = jnp.logical_or(term, trunc)
            out = dict(
                obs=obs,
                actions=action,
                next_obs=info["final_observation"],
                rewards=reward.astype(jnp.float32) * alive,
                mask=alive,
            )
            out = {k: jnp.where(alive, v, jnp.zeros_like(v)) if k != "mask" else v for k, v in out.items()}
            return (obs2, state2, jnp.logical_and(alive, ~done)), out

        _, traj = jax.lax.scan(step, (obs, state, jnp.asarray(True)), jax.random.split(k_run, horizon))
        return traj

    traj = jax.vmap(one)(jax.random.split(key, num_episodes))
    traj["actions"] = traj["actions"].astype(jnp.int32 if discrete else jnp.float32)
    return Demonstrations(**traj)


def policy_act_fn(policy, agent, greedy: bool = False):
    """`act_fn` for `rollout` from a trained policy (`evil.ppo.make_policy`)."""

    def act(key, obs, state):
        dist = policy(agent, obs)
        return dist.mode() if greedy else dist.sample(seed=key)

    return act


def train_expert(
    ppo_cfg,
    env,
    env_params,
    key,
    num_updates: int,
    chunk: int | None = None,
    checkpoint=None,
    on_chunk=None,
    on_resume=None,
):
    """PPO on the environment's true reward. Returns (agent, per-update metrics as numpy arrays).

    Runs in compiled chunks of `chunk` updates (default: all at once); with a `checkpoint` path, each chunk is
    saved and a rerun resumes from it — with bit-identical results, since a chunked run performs the very
    same updates as one call.
    """
    from evil.checkpoint import key_list, remove_checkpoint, run_chunked
    from evil.ppo import make_train

    train = jax.jit(make_train(ppo_cfg, env, None, max_updates=num_updates))
    fresh = jax.jit(lambda k: train.init_state(k, env_params))

    def init():
        state = fresh(key)
        return {"state": state, "metrics": train.empty_metrics(), "done": state.update}

    def step(carry, end):
        state, m = train(key, None, env_params, end, carry["state"], num_updates)
        idx = jnp.arange(num_updates)
        fresh_rows = (idx >= carry["done"]) & (idx < end)
        metrics = jax.tree.map(lambda old, new: jnp.where(fresh_rows, new, old), carry["metrics"], m)
        return {"state": state, "metrics": metrics, "done": state.update}

    meta = {"config": dataclasses.asdict(ppo_cfg), "key": key_list(key), "num_updates": num_updates}
    out = run_chunked(
        step, init, num_updates, chunk or num_updates, checkpoint, meta, on_chunk=on_chunk, on_resume=on_resume
    )
    if checkpoint is not None:
        remove_checkpoint(checkpoint)  # the agent and metrics are returned: the run is done
    return out["state"].agent, jax.device_get(out["metrics"])


# --- files ---------------------------------------------------------------------------------------------------
def env_params_to_dict(env_params) -> dict:
    return {k: np.asarray(v).tolist() for k, v in dataclasses.asdict(env_params).items()}


def save_demos(path_stem: str | Path, demos: Demonstrations, **meta: Any) -> tuple[Path, Path]:
    """Write `<stem>.npz` and `<stem>.json`. `meta` should name env, dynamics, env_params, expert_return, seed."""
    stem = Path(path_stem)
    arrays = {k: np.asarray(v) for k, v in demos.arrays().items()}
    full_meta = {
        "schema_version": SCHEMA_VERSION,
        **demos.meta,
        **meta,
        "num_trajectories": int(arrays["obs"].shape[0]),
        "horizon": int(arrays["obs"].shape[1]),
        "obs_dim": int(arrays["obs"].shape[2]),
        "discrete": bool(arrays["actions"].ndim == 2),
        "action_dim": 0 if arrays["actions"].ndim == 2 else int(arrays["actions"].shape[2]),
        "mean_return": float((arrays["rewards"] * arrays["mask"]).sum(1).mean()),
    }
    npz = save_npz(stem.with_suffix(".npz"), **arrays)
    js = save_json(stem.with_suffix(".json"), full_meta)
    return npz, js


def load_demos(
    path_stem: str | Path,
    env: str | None = None,
    *,
    spec=None,
    dynamics: str | None = None,
    kind: str | None = None,
    env_params=None,
) -> Demonstrations:
    """Load and validate `<stem>.npz` + `<stem>.json`; every error names the offending file.

    What the caller expects is checked too: `env` (a name) or `spec` (an `EnvSpec`: name, observation size, action
    type, size and range), `dynamics` (with `spec`, also their env params, or the given `env_params`) and `kind`
    ("demos" | "heldout")."""
    stem = Path(path_stem)
    if stem.suffix in (".npz", ".json"):
        stem = stem.with_suffix("")
    npz_path, meta_path = stem.with_suffix(".npz"), stem.with_suffix(".json")
    meta = load_json(meta_path)
    check_meta(meta_path, meta)
    check_expected(meta_path, meta, env=env, spec=spec, dynamics=dynamics, kind=kind, env_params=env_params)
    data = load_npz(npz_path)
    check_arrays(npz_path, data, meta, spec=spec)
    return Demonstrations.create(meta, **{k: data[k] for k in FIELDS})
