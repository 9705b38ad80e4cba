"""Does a recovered Gridworld reward pay for the goals, or only for finishing fast? Each reward judged on the same
layouts with termination switched off.

    python benchmarks/goal_horizon.py                                  # EvIL's and AIRL's rewards, seeds 0-2
    python benchmarks/goal_horizon.py --methods evil --seeds 0 --dynamics train val
    python benchmarks/goal_horizon.py --methods --with-termination      # the references in the pipeline's env
    python benchmarks/goal_horizon.py --methods --rewards neither=data/ablate/neither   # any seed<s>/reward.* folder

On this Gridworld the episode ends once goal 1 and then goal 2 are found, so a constant negative reward (a time
penalty) has the true reward's optimal policy on every layout, and stage `transfer` cannot tell it from a reward
that pays for the goals. Here the layouts run with `NoTermination`: the episode goes on to the time limit (30 steps)
whatever the agent does, and the goals pay as before, once each. A time penalty then costs every policy the same,
so only a reward that encodes the goals still trains agents to collect them.

Each reward is judged by the pipeline's judge on that env (`pipeline.judge.judge_reward`: the one rescaling rule,
`transfer.gridworld`'s PPO and budget, key `judge_key(seed, dynamics)`), beside its references on the same env and
by the same judge, with seed 0's key: the true reward (the ceiling; the env's own reward, written as the goals the
step found), the null reward R = 0, and `goals_left_reward` (−the goals left on the grid: a linear state-only reward,
as both methods' are, that has the true reward's optimal policy with goal termination and still pays for the goals
without it). A random policy (0) and the BFS oracle (1) normalise the return (`evil.family_judge.reference_family`,
the references of stage `family`). `--methods` with no names judges only these references. Prints one JSON line per
(reward, dynamics). A diagnostic: it changes no saved reward and no pipeline output. Run it after
`dvc repro online@gridworld-evil online@gridworld-airl`.
"""

from __future__ import annotations

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
import pipeline  # noqa: F401  (the stages' shared compilation cache, also before jax)

# isort: on

import argparse
import dataclasses
import functools
import json
from pathlib import Path

import jax
import jax.numpy as jnp

from evil.envs import gridworld, make_env_from_config
from evil.evaluate import normalized_return
from evil.family_judge import reference_family
from evil.io import load_reward
from evil.params import load_config
from pipeline.judge import judge_key, judge_reward

DATA = Path("data/online")


class NoTermination(gridworld.Gridworld):
    """The Gridworld with its goal termination removed: every episode lasts `max_steps_in_episode` steps."""

    def is_terminated(self, state, params):
        return jnp.zeros((), bool)


def references(spec, env_params, key, episodes: int) -> tuple[float, float]:
    """(random policy's, BFS oracle's) mean true return on `env_params` (the oracle acts at random once done)."""
    one = jax.tree.map(lambda x: jnp.asarray(x)[None], env_params)  # a family of one member
    random, oracle = reference_family(spec, one, int(env_params.max_steps_in_episode), key, episodes)
    return float(random[0]), float(oracle[0])


def goals_left(obs) -> jax.Array:
    """How many goals are still on the grid (a found goal's channel is cleared)."""
    grid = obs.reshape(-1, gridworld.NUM_CHANNELS)
    return grid[:, gridworld.GOAL1].sum() + grid[:, gridworld.GOAL2].sum()


def true_reward(params, obs, action, next_obs):
    """The env's own reward as a reward of (s, s'): 1 for each goal the step found (goal 2 counts only after goal
    1, whose channel alone clears first), so the true reward goes through the same judge as every other."""
    return goals_left(obs) - goals_left(next_obs)


def null_reward(params, obs, action, next_obs):
    """R = 0: what the judge's agents do with no reward at all."""
    return jnp.zeros((), jnp.float32)


def goals_left_reward(params, obs, action, next_obs):
    """−(goals still on the grid after the step): a state-only reward, linear in the observation (the class both
    methods' Gridworld rewards live in), with the true reward's optimal policy on every layout with goal
    termination, that also pays for the goals without it (the reference a recovered reward is held to here)."""
    return -goals_left(next_obs)


REFERENCES = {"true": true_reward, "null": null_reward, "goals-left": goals_left_reward}  # seed 0's key


def print_row(dynamics, rand, oracle, name, seed, ret, **extra) -> None:
    normalised = normalized_return(ret, rand, oracle)
    out = dict(reward=name, seed=seed, dynamics=dynamics, normalized_return=round(normalised, 4), **extra)
    out.update({"return": round(ret, 4), "random": round(rand, 4), "oracle": round(oracle, 4)})
    print(json.dumps(out), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--methods", nargs="*", default=["evil", "airl"], choices=("evil", "airl"))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--dynamics", nargs="+", default=["train", "test"], choices=("train", "val", "test"))
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--with-termination", action="store_true", help="the pipeline's own env instead (a check)")
    ap.add_argument("--rewards", nargs="*", default=[], metavar="NAME=DIR", help="more rewards: DIR/seed<s>/reward.*")
    args = ap.parse_args()
    cfg = load_config(args.params)
    base = make_env_from_config(cfg.envs, "gridworld")
    spec = base if args.with_termination else dataclasses.replace(base, env=NoTermination(base.env.size))
    folders = {m: DATA / f"gridworld-{m}" for m in args.methods}
    for item in args.rewards:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            raise SystemExit(f"--rewards expects NAME=DIR, got {item!r}")
        folders[name] = Path(folder)
    rewards = {
        (m, s): load_reward(f / f"seed{s}" / "reward", spec=base) for m, f in folders.items() for s in args.seeds
    }
    for dyn in args.dynamics:
        env_params = spec.params(dyn)
        rand, oracle = references(spec, env_params, jax.random.PRNGKey(0), cfg.evaluation.episodes)
        row = functools.partial(print_row, dyn, rand, oracle)
        for name, reward_fn in REFERENCES.items():
            row(name, 0, judge_reward(cfg, spec, env_params, dyn, reward_fn, None, judge_key(0, dyn))["return"])
        for (method, seed), (reward_fn, params, _) in rewards.items():
            judged = judge_reward(cfg, spec, env_params, dyn, reward_fn, params, judge_key(seed, dyn))
            row(method, seed, judged["return"], judge_reward_factor=round(judged["judge_reward_factor"], 4))


if __name__ == "__main__":
    main()
