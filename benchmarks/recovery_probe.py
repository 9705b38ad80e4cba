"""The underspecified Pointmass (issue 14): which known-structure reward can be judged at all, and can the
fitness see the obstacle? Two probes on the experts' `obstacle` demo set (run `dvc repro experts@pointmass`):

    python benchmarks/recovery_probe.py judge --rewards goal_distance reach:0.02:0.02 reach:0.002:0.02
    python benchmarks/recovery_probe.py fitness --reward reach:0.002:0.02 --k 10 30 --keys 8

`judge`: each reward at the TRUE goal, trained by the stage's judge (fresh PPO agents, `transfer.pointmass`, the
judge's rescaling rule) in the demos' own arena (the obstacle set: the dynamics the choice may be made on), beside
the environment's own reward (the ceiling) and R = 0 (the floor), with the same keys. Normalised against that
arena's expert and random policy (recovery_sets.json). `reach:TAU:PULL[:RADIUS]` is `evil.recovery.GoalReach` with
its indicator's width TAU, its pull PULL and radius RADIUS (default the env's goal_radius; the stage's `goal_reach`
is reach:0.02:0.02). `--goal X Y` judges every reward at that goal leaf instead of the truth. `--arena transfer`
judges in the stage's transfer arena instead (the reported one: for references beside a reported number, e.g. the
wrong goal's or R = 0's return there, never for a choice).

`fitness`: the ES fitness (cross-entropy of the trained members on the demos, lower is better) of candidate
obstacles with the goal at its truth, paired over `--keys` training keys at each k: the truth, no obstacle,
the truth mirrored below the diagonal, an obstacle on the goal, and the search's initial one; with
`--goal-scale F ...`, the obstacle at its truth and the goal leaf at F x the true goal instead. Prints each
candidate's mean difference from the truth (positive: the truth is better) and its standard error.

params.yaml overrides (dotlist) follow the probe's name, e.g. `fitness recovery.pointmass.evil.fitness=action_mse
--k 30` or `judge envs.pointmass.goal_x=-0.1 envs.pointmass.goal_y=-0.2` (that truth's demos must exist: run
`python -m pipeline.experts pointmass` with the same overrides in a copy of the repository).
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
import pipeline  # noqa: F401  (the stages' shared compilation cache, also before jax)
# isort: on

import argparse
import dataclasses
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from evil import recovery
from evil.evaluate import normalized_return
from evil.io import load_json
from evil.params import load_config
from evil.rewards import LearnedReward
from evil.transfer import Rescaled, evaluate_agents, judge_factor, train_on_reward
from pipeline import underspecified as us
from pipeline.common import RESULTS
from pipeline.judge import judge_ppo


@dataclasses.dataclass(frozen=True)
class ReachConfig:
    """`GoalReachRewardConfig` with the indicator's width and the pull as arguments."""

    init_goal: tuple[float, float]
    tau: float
    pull: float
    radius: float | None = None  # the indicator's radius (None: the env's goal_radius)

    def build(self, spec):
        p = spec.train_params
        radius = float(p.goal_radius) if self.radius is None else self.radius
        net = recovery.GoalReach(self.init_goal, float(p.step_size), radius, self.tau, self.pull)
        return LearnedReward(net, spec.obs_dim, spec.action_dim, spec.discrete, True)


def reward_config(name: str, init_goal):
    if name == "goal_distance":
        return recovery.GoalRewardConfig(init_goal)
    kind, tau, pull, *radius = name.split(":")
    assert kind == "reach", name
    return ReachConfig(tuple(init_goal), float(tau), float(pull), float(radius[0]) if radius else None)


def zero_reward(params, obs, action, next_obs):
    return jnp.zeros(())


def judge(cfg, names, seed, goal=None, arena_name="obstacle"):
    spec, arena = us._set_params(cfg, arena_name)
    demos = us._demos(cfg, "obstacle", "demos")  # the judge's rescaling rule reads the stage's demos in either arena
    heldout = us._demos(cfg, arena_name, "heldout")
    ref = load_json(RESULTS / "experts" / "pointmass" / "recovery_sets.json")[arena_name]
    expert_r, random_r = float(ref["expert_return"]), float(ref["random_return"])
    tcfg, ppo_cfg = cfg.transfer.pointmass, judge_ppo(cfg, "pointmass")
    truth = {"goal_x": cfg.envs.pointmass.goal_x, "goal_y": cfg.envs.pointmass.goal_y}
    if goal is not None:  # the rewards' goal leaf somewhere else than the truth (e.g. where a stage ended)
        truth = {"goal_x": goal[0], "goal_y": goal[1]}
    k_train, k_eval = jax.random.split(jax.random.PRNGKey(1000 + seed))
    rows = [("true", None, None), ("null", zero_reward, None)]
    for name in names:
        reward = reward_config(name, (0.0, 0.0)).build(spec)
        lo, hi = recovery.POINTMASS_RANGES["goal_x"]
        params = {"params": {"goal": recovery.from_bounded(jnp.asarray([truth["goal_x"], truth["goal_y"]]), lo, hi)}}
        factor = judge_factor(reward, params, demos)
        rows.append((name, Rescaled(reward), (params, jnp.float32(factor))))
    for name, fn, params in rows:
        t = time.time()
        agents, _ = train_on_reward(spec, arena, fn, params, ppo_cfg, tcfg.num_updates, k_train, tcfg.seeds)
        returns, ces = evaluate_agents(spec, arena, ppo_cfg, agents, k_eval, cfg.evaluation.episodes, heldout)
        norm = [normalized_return(float(r), random_r, expert_r) for r in returns]
        print(
            json.dumps(
                dict(
                    reward=name,
                    normalized_return=round(float(np.mean(norm)), 3),
                    per_seed=[round(x, 3) for x in norm],
                    cross_entropy=round(float(np.mean(ces)), 3),
                    factor=None if params is None else round(float(params[1]), 4),
                    s=round(time.time() - t, 1),
                )
            ),
            flush=True,
        )


def fitness(cfg, reward_name, ks, keys, seed, goal_scale=()):
    e = cfg.envs.pointmass
    spec, base = us._set_params(cfg, "obstacle")
    demos = us._demos(cfg, "obstacle", "demos")
    ecfg = cfg.recovery.pointmass.evil
    # The members' program is compiled for at most inner.max updates: room for the largest k asked for.
    inner = dataclasses.replace(ecfg.inner, max=max(max(ks), ecfg.inner.max))
    ecfg = dataclasses.replace(ecfg, reward=reward_config(reward_name, (0.0, 0.0)), inner=inner)
    init = us.inits(cfg)
    ev = us.make_recovery_evil(ecfg, spec, demos, base, init)
    state = ev.init(jax.random.PRNGKey(seed))
    goal = {"goal_x": e.goal_x, "goal_y": e.goal_y}
    truth = {"obstacle_r": e.obstacle_r, "obstacle_theta": e.obstacle_theta, "obstacle_radius": e.obstacle_radius}
    goal_r, goal_theta = float(np.hypot(e.goal_x, e.goal_y)), float(np.arctan2(e.goal_y, e.goal_x))
    candidates = {
        "truth": truth,
        "none": {**truth, "obstacle_radius": 1e-3},
        "mirrored": {**truth, "obstacle_theta": -e.obstacle_theta},
        "on_goal": {"obstacle_r": goal_r, "obstacle_theta": goal_theta, "obstacle_radius": e.obstacle_radius},
        "init": {k: init[k] for k in recovery.OBSTACLE_PARAMS},
    }
    candidates = {name: {**goal, **c} for name, c in candidates.items()}
    if goal_scale:  # the obstacle at its truth, the goal leaf moved along the ray through the true goal
        candidates = {"truth": {**goal, **truth}}
        for f in goal_scale:
            candidates[f"goal x{f}"] = {"goal_x": f * e.goal_x, "goal_y": f * e.goal_y, **truth}
    genome = ev.mean_genome(state)
    kind = "goal_distance" if reward_name == "goal_distance" else "goal_reach"  # both: one `goal` leaf
    genomes = [recovery.truth_genome(genome, kind, c) for c in candidates.values()]
    pop = jax.tree.map(lambda *xs: jnp.stack(xs), *genomes)
    for k in ks:
        t = time.time()
        fits = np.stack(
            [np.asarray(ev.evaluate_population(state, pop, jax.random.PRNGKey(10_000 + i), k)[0]) for i in range(keys)]
        )
        diff = fits - fits[:, :1]
        out = {
            name: f"{diff[:, j].mean():+.3f} ± {diff[:, j].std(ddof=1) / np.sqrt(keys):.3f}"
            for j, name in enumerate(candidates)
            if j
        }
        print(
            json.dumps(
                dict(
                    reward=reward_name,
                    k=k,
                    truth_fitness=round(float(fits[:, 0].mean()), 3),
                    **out,
                    s=round(time.time() - t, 1),
                )
            ),
            flush=True,
        )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("probe", choices=("judge", "fitness"))
    ap.add_argument("--rewards", nargs="+", default=["goal_distance"])
    ap.add_argument("--reward", default="goal_distance")
    ap.add_argument("--k", type=int, nargs="+", default=[10])
    ap.add_argument("--keys", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--goal", type=float, nargs=2, default=None, help="judge: the goal leaf (default: the truth)")
    ap.add_argument("--arena", choices=("obstacle", "transfer"), default="obstacle", help="judge: where (see above)")
    ap.add_argument("--goal-scale", type=float, nargs="*", default=[], help="fitness: goal leaves f x the true goal")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("overrides", nargs="*", help="params overrides, e.g. recovery.pointmass.evil.fitness=action_mse")
    args = ap.parse_args()
    cfg = load_config(args.params, args.overrides)
    if args.probe == "judge":
        judge(cfg, args.rewards, args.seed, args.goal, args.arena)
    else:
        fitness(cfg, args.reward, args.k, args.keys, args.seed, args.goal_scale)


if __name__ == "__main__":
    main()
