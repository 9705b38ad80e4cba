"""Transfer a recovered reward: train fresh PPO agents on it under any dynamics and evaluate them.

As a library: `train_on_reward(...)` and `evaluate_agents(...)`. As a command:

    python -m evil.transfer --reward data/online/gridworld-evil/seed0/reward --env gridworld \\
        [--dynamics test] [walls=...../...../##.##/...../.....] [torque_scale=5.0] [--updates N] [--seeds 3]

prints the true return (mean ± standard error over PPO seeds, each over `--episodes` fresh episodes), the
normalised return when a reference is known (the expert of that dynamics from results/experts/<env>/, or the
oracle for overridden dynamics), and the cross-entropy against demonstrations given with `--demos`.
`--reward true` trains on the environment's own reward instead: what the same judge reaches with a perfect reward.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import yaml

import evil  # noqa: F401  (XLA flags before jax)
from evil.demos import Demonstrations, policy_act_fn
from evil.evaluate import cross_entropy, episode_returns, normalized_return, random_act_fn
from evil.ppo import PPOConfig, make_policy, make_train

TRUE_REWARD = "true"  # `--reward true`: the environment's own reward


@dataclasses.dataclass(frozen=True)
class Rescaled:
    """`reward_fn` times a positive factor that is part of the params, `(reward_params, factor)`: every factor
    shares one compiled judge (a factor baked into the function would compile a program per reward)."""

    reward_fn: Callable

    def __call__(self, params, obs, action, next_obs):
        reward_params, factor = params
        return factor * self.reward_fn(reward_params, obs, action, next_obs)


def mean_abs_reward(reward_fn, reward_params, demos: Demonstrations) -> float:
    """Mean |r| of `reward_fn` over the demonstrations' valid transitions (`reward_fn=None`: the recorded reward)."""
    mask = jnp.asarray(demos.mask, jnp.float32)
    if reward_fn is None:
        r = jnp.asarray(demos.rewards)
    else:
        r = jax.vmap(jax.vmap(lambda o, a, n: reward_fn(reward_params, o, a, n)))(
            jnp.asarray(demos.obs), jnp.asarray(demos.actions), jnp.asarray(demos.next_obs)
        )
    return float((jnp.abs(r) * mask).sum() / jnp.maximum(mask.sum(), 1.0))


def judge_factor(reward_fn, reward_params, demos: Demonstrations) -> float:
    """The judge's one rule for every method: the positive factor c that gives c·r the environment's own mean |r|
    over the expert's transitions. A positive factor keeps the optimal policy; what it fixes is the size of the
    returns the judge's PPO must fit (its value loss is clipped, so size matters). 1 for a reward that is ~0 there."""
    target, level = mean_abs_reward(None, None, demos), mean_abs_reward(reward_fn, reward_params, demos)
    return target / level if level > 1e-8 and target > 0 else 1.0


@functools.cache
def _reward_trainer(ppo_cfg: PPOConfig, env, reward_fn, num_updates: int):
    """One compiled program per (PPO config, env, reward function, length): reward and env params are arguments,
    so judging many rewards, seeds or layouts reuses it (and the persistent compilation cache can serve it)."""
    train = make_train(ppo_cfg, env, reward_fn, max_updates=num_updates)
    return jax.jit(jax.vmap(lambda k, rp, ep: train(k, rp, ep, num_updates), in_axes=(0, None, None)))


def train_on_reward(spec, env_params, reward_fn, reward_params, ppo_cfg: PPOConfig, num_updates: int, key, seeds: int):
    """`seeds` fresh PPO agents trained on `reward_fn(reward_params, ...)` under `env_params`, in one vmapped call.

    Returns (stacked agents, per-update metrics [seeds, num_updates])."""
    run = _reward_trainer(ppo_cfg, spec.env, reward_fn, int(num_updates))
    state, metrics = run(jax.random.split(key, seeds), reward_params, env_params)
    return state.agent, metrics


@functools.cache
def _agent_evaluator(
    ppo_cfg: PPOConfig, env, action_dim: int, discrete: bool, episodes: int, horizon: int, with_demos: bool
):
    policy = make_policy(ppo_cfg, action_dim, discrete)

    def one(agent, k, env_params, demos):
        ret = episode_returns(env, env_params, policy_act_fn(policy, agent), k, episodes, horizon).mean()
        if not with_demos:
            return ret, jnp.nan
        return ret, cross_entropy(policy, agent, demos.obs, demos.actions, demos.mask)

    return jax.jit(jax.vmap(one, in_axes=(0, 0, None, None)))


def evaluate_agents(spec, env_params, ppo_cfg, agents, key, episodes: int, demos: Demonstrations | None = None):
    """Per agent (leading axis of `agents`): mean true return over `episodes` fresh episodes, and CE on demos."""
    horizon = int(env_params.max_steps_in_episode)  # a shape: static, while the rest of env_params is an argument
    run = _agent_evaluator(ppo_cfg, spec.env, spec.action_dim, spec.discrete, int(episodes), horizon, demos is not None)
    n = jax.tree.leaves(agents)[0].shape[0]
    returns, ces = run(agents, jax.random.split(key, n), env_params, demos)
    return np.asarray(returns), np.asarray(ces)


def random_return(spec, env_params, key, episodes: int) -> float:
    act = random_act_fn(spec.env, env_params)
    return float(jax.jit(lambda k: episode_returns(spec.env, env_params, act, k, episodes).mean())(key))


class OverrideError(ValueError):
    """A `field=value` env override that does not fit the env's parameters; the CLI reports it as a usage error."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer (>= 1), got {value}")
    return value


def _check_override(key: str, value: str, parsed, arr: np.ndarray) -> None:
    """The values an override may take beyond its shape: integral ints, true/false bools, finite floats."""
    flat = np.asarray(parsed, dtype=object).reshape(-1)
    if arr.dtype == np.bool_ and not all(isinstance(v, bool) for v in flat):
        raise OverrideError(f"{key}={value!r}: expected true or false")
    if np.issubdtype(arr.dtype, np.integer) and not all(isinstance(v, int) and not isinstance(v, bool) for v in flat):
        raise OverrideError(f"{key}={value!r}: expected an integer")
    if np.issubdtype(arr.dtype, np.floating) and (any(isinstance(v, bool) for v in flat) or not np.isfinite(arr).all()):
        raise OverrideError(f"{key}={value!r}: expected a finite number")
    if key == "max_steps_in_episode" and int(arr.min()) < 1:
        raise OverrideError(f"{key}={value!r}: an episode needs at least 1 step")


def parse_env_overrides(spec, base_params, pairs: list[str]):
    """`field=value` pairs onto EnvParams. Gridworld `walls` takes rows joined by '/', '#' for a wall.

    Raises `OverrideError` naming the pair and what it expected."""
    fields = {f.name for f in dataclasses.fields(base_params)}
    changes = {}
    for pair in pairs:
        if "=" not in pair:
            raise OverrideError(f"env override {pair!r} is not key=value")
        key, value = pair.split("=", 1)
        if key not in fields:
            raise OverrideError(f"{spec.name} has no env parameter {key!r}; valid: {sorted(fields)}")
        current = np.asarray(getattr(base_params, key))
        if key == "walls":
            from evil.envs.gridworld import layout_from_strings

            try:
                changes[key] = layout_from_strings(value.split("/"))
            except ValueError as exc:
                raise OverrideError(f"walls={value!r}: {exc}") from exc
            if changes[key].shape != current.shape:
                raise OverrideError(f"walls={value!r}: a {changes[key].shape} layout, expected {current.shape}")
            continue
        try:
            parsed = yaml.safe_load(value)
            changes[key] = jnp.asarray(parsed, dtype=current.dtype).reshape(current.shape)
        except (yaml.YAMLError, TypeError, ValueError, OverflowError) as exc:
            raise OverrideError(f"{key}={value!r}: expected shape {current.shape} of {current.dtype}") from exc
        _check_override(key, value, parsed, np.asarray(changes[key]))
    return base_params.replace(**changes)


def main(argv: list[str] | None = None) -> None:
    from evil.envs import DYNAMICS, ENV_NAMES, make_env_from_config
    from evil.io import FileFormatError, load_json, load_reward
    from evil.params import ConfigError, load_config

    ap = argparse.ArgumentParser(prog="python -m evil.transfer", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--reward",
        required=True,
        help=f"saved reward stem (<stem>.msgpack + <stem>.json), or {TRUE_REWARD!r}: the env's own reward, the "
        "reference a recovered one is judged against",
    )
    ap.add_argument("--env", required=True, choices=ENV_NAMES, help=" | ".join(ENV_NAMES))
    ap.add_argument("--dynamics", default="test", choices=DYNAMICS, help="base dynamics (default test)")
    ap.add_argument("--params", default="params.yaml", help="params file for the env and PPO settings")
    ap.add_argument(
        "--updates", type=_positive_int, default=None, help="PPO updates (default: transfer.<env>.num_updates)"
    )
    ap.add_argument("--seeds", type=_positive_int, default=3, help="fresh PPO agents to average (default 3)")
    ap.add_argument("--episodes", type=_positive_int, default=1000, help="fresh episodes per agent (default 1000)")
    ap.add_argument("--demos", default=None, help="demonstrations stem for the cross-entropy")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("overrides", nargs="*", help="EnvParams overrides, e.g. torque_scale=5.0")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(args.params)
        spec = make_env_from_config(cfg.envs, args.env)
        if args.reward == TRUE_REWARD:
            reward, reward_params, meta = None, None, {}  # None: PPO trains on the env's reward
        else:
            reward, reward_params, meta = load_reward(args.reward, spec=spec)  # its env and sizes too
        demos = None
        if args.demos:
            from evil.demos import load_demos

            demos = load_demos(args.demos, spec=spec)  # any dynamics: the user picks what to compare with
        base = spec.params(args.dynamics)
    except (ConfigError, FileFormatError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from exc
    except ValueError as exc:  # the env's own checks (unknown dynamics, options)
        ap.error(str(exc))
    try:
        env_params = parse_env_overrides(spec, base, args.overrides)
    except OverrideError as exc:
        ap.error(str(exc))
    tcfg = getattr(cfg.transfer, args.env)
    ppo_cfg = tcfg.ppo
    updates = tcfg.num_updates if args.updates is None else args.updates
    key = jax.random.PRNGKey(args.seed)
    k_train, k_eval, k_rand = jax.random.split(key, 3)
    if reward is not None and tcfg.reward_rule == "true_mean_abs":  # the pipeline judge's rule, when it can apply
        from pathlib import Path

        from evil.demos import load_demos

        stem = Path("data/experts") / args.env / "train_demos"
        factor = 1.0
        if stem.with_suffix(".npz").exists():
            try:  # the pipeline judge's train demos: the train dynamics of this env, or the factor means nothing
                train_demos = load_demos(stem, spec=spec, dynamics="train", kind="demos")
            except FileFormatError as exc:
                print(f"error: {exc}", file=sys.stderr)
                raise SystemExit(2) from exc
            factor = judge_factor(reward, reward_params, train_demos)
        print(f"judge's reward factor ({tcfg.reward_rule} over {stem}): {factor:.4g}")
        reward, reward_params = Rescaled(reward), (reward_params, jnp.asarray(factor, jnp.float32))
    agents, _ = train_on_reward(spec, env_params, reward, reward_params, ppo_cfg, updates, k_train, args.seeds)
    returns, ces = evaluate_agents(spec, env_params, ppo_cfg, agents, k_eval, args.episodes, demos)
    r_rand = random_return(spec, env_params, k_rand, args.episodes)
    se = returns.std(ddof=1) / np.sqrt(len(returns)) if len(returns) > 1 else 0.0
    print(f"return: {returns.mean():.4f} ± {se:.4f} over {args.seeds} PPO seeds x {args.episodes} episodes")
    print(f"random policy return: {r_rand:.4f}")
    reference = None
    if not args.overrides:
        try:
            reference = load_json(f"results/experts/{args.env}/metrics.json")[args.dynamics]["expert_return"]
            label = f"expert ({args.dynamics} dynamics)"
        except (FileFormatError, KeyError):
            reference = None
    if reference is None:
        from evil.oracles import oracle_act_fn

        oracle = oracle_act_fn(spec, env_params)
        if oracle is not None:
            reference = float(
                jax.jit(lambda k: episode_returns(spec.env, env_params, oracle, k, args.episodes).mean())(k_rand)
            )
            label = "oracle"
    if reference is not None:
        norm = [normalized_return(r, r_rand, reference) for r in returns]
        print(f"normalised return vs {label} ({reference:.4f}): {np.mean(norm):.4f}")
    if demos is not None:
        print(f"cross-entropy vs {args.demos}: {np.nanmean(ces):.4f}")


if __name__ == "__main__":
    main()
