"""Stage `underspecified@<experiment>`: recover the Pointmass obstacle and the reward's goal from demonstrations.

The simulator is known except its obstacle (polar centre r, theta and radius); the reward is known in structure
(r = -||pos - goal||, `recovery.pointmass.reward: goal_distance`) or a learned MLP (`mlp`). The obstacle leaves
and the reward are ONE genome trained by EvIL's one vmapped generation (`evil.recovery`'s hooks of `evil.es`).
Experiments (demo sets of experts@pointmass, the goal fixed at envs.pointmass.goal_x/goal_y):
  obstacle     demos made WITH the obstacle envs.pointmass.obstacle_*: its centre, radius and the goal should be
               recovered; the recovered reward is then judged in the transfer arena
               (envs.pointmass.transfer_obstacle_*) by fresh PPO agents (the judge's rule, `evil.transfer`) against
               that arena's own expert and random.
  no-obstacle  demos made without one: the recovered obstacle must get out of the expert's way.
For every seed in `seeds` (in parallel, each kept as it finishes so a killed stage resumes: `pipeline.resumable`)
writes results/underspecified/<experiment>/{recovered.json, trajectory.csv, arena.npz, summary_rows.json,
metrics.json} (read by app/recovery_files.py) and data/underspecified/<experiment>/seed<s>/reward.{msgpack,json}.
Inputs are checked first.
"""

from __future__ import annotations

import dataclasses
import functools
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from evil import recovery, transitions
from evil.config import Config
from evil.demos import load_demos
from evil.envs import make_env_from_config
from evil.evaluate import normalized_return
from evil.io import FileFormatError, load_json, save_csv, save_json, save_npz, save_params
from evil.params import ConfigError
from evil.transfer import Rescaled, evaluate_agents, judge_factor, train_on_reward
from pipeline.common import DATA, RESULTS, Progress, Staging, run_main, summary_row, write_stage_summary
from pipeline.judge import judge_key, judge_ppo
from pipeline.resumable import TaskStore, map_resumable

EXPERIMENTS = ("obstacle", "no-obstacle")
NAMES = recovery.POINTMASS_PARAMS
GRID = 41


def _set_params(cfg: Config, name: str):
    spec = make_env_from_config(cfg.envs, "pointmass")
    return spec, recovery.pointmass_set_params(spec.train_params, cfg.envs.pointmass, name)


def _demos(cfg: Config, name: str, kind: str):
    """A recovery set's demos / heldout, checked against the env and the set's own env params (FileFormatError)."""
    spec, params = _set_params(cfg, name)
    stem = DATA / "experts" / "pointmass" / f"{name}_{kind}"
    return load_demos(stem, spec=spec, dynamics=name, kind=kind, env_params=params)


def transfer_reference() -> tuple[float, float]:
    """(expert return, random return) of the transfer arena, from experts@pointmass."""
    path = RESULTS / "experts" / "pointmass" / "recovery_sets.json"
    try:
        m = load_json(path)["transfer"]
        ref = float(m["expert_return"]), float(m["random_return"])
    except (KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(f"{path}: no transfer expert_return / random_return ({exc!r})") from exc
    if not np.all(np.isfinite(ref)):
        raise FileFormatError(f"{path}: the transfer expert / random returns {ref} are not finite")
    return ref


def evil_config(cfg: Config):
    """The stage's EvilConfig: `recovery.pointmass.evil`, the reward swapped for the goal-distance one if chosen,
    one generation per host call (the trajectory records the ES mean after every generation)."""
    rcfg = cfg.recovery.pointmass
    ecfg = dataclasses.replace(rcfg.evil, chunk=1)
    if rcfg.reward in recovery.GOAL_LEAF_KINDS:
        if ecfg.distill.enabled or ecfg.restarts.count > 1:
            raise ConfigError(
                f"recovery.pointmass.reward={rcfg.reward} has no network to distil or negate: set "
                "recovery.pointmass.evil.distill.enabled=false and recovery.pointmass.evil.restarts.count=1"
            )
        kind = recovery.GoalRewardConfig if rcfg.reward == "goal_distance" else recovery.GoalReachRewardConfig
        ecfg = dataclasses.replace(ecfg, reward=kind((rcfg.init_goal_x, rcfg.init_goal_y)))
    return ecfg


def inits(cfg: Config) -> dict:
    r = cfg.recovery.pointmass
    return {
        "goal_x": r.init_goal_x,
        "goal_y": r.init_goal_y,
        "obstacle_r": r.init_obstacle_r,
        "obstacle_theta": r.init_obstacle_theta,
        "obstacle_radius": r.init_obstacle_radius,
    }


def truths(cfg: Config, experiment: str) -> dict:
    """Each leaf's truth (None: there is none, the no-obstacle demos' obstacle centre)."""
    e = cfg.envs.pointmass
    t = {"goal_x": e.goal_x, "goal_y": e.goal_y, "obstacle_r": e.obstacle_r, "obstacle_theta": e.obstacle_theta}
    t["obstacle_radius"] = e.obstacle_radius
    if experiment == "no-obstacle":
        t.update(obstacle_r=None, obstacle_theta=None, obstacle_radius=0.0)
    return {k: (None if v is None else float(v)) for k, v in t.items()}


def check_inputs(experiment: str, cfg: Config) -> None:
    """Everything the stage reads, before any training."""
    evil_config(cfg)
    _demos(cfg, experiment, "demos")
    if experiment == "obstacle":
        _demos(cfg, "transfer", "heldout")
        transfer_reference()


def _errors(name: str, truth, estimate: float) -> tuple:
    if truth is None:
        return None, None
    diff = float(recovery.wrap_angle(estimate - truth)) if name == "obstacle_theta" else estimate - truth
    abs_err = abs(diff)
    return abs_err, (abs_err / abs(truth) if truth != 0 else None)


def _positions(demos) -> np.ndarray:
    """Every valid position the expert is seen at (obs and next obs), float[M, 2]."""
    mask = np.asarray(demos.mask, bool)
    obs, nxt = np.asarray(demos.obs)[..., :2], np.asarray(demos.next_obs)[..., :2]
    return np.concatenate([obs[mask], nxt[mask]])


def out_of_way(estimate: np.ndarray, init: dict, positions: np.ndarray, step_size: float) -> dict:
    """The no-obstacle criterion's parts: demo positions inside the recovered obstacle, its radius over its
    initial one, and whether its centre lies outside the visited region (farther than one step from every
    position the expert was seen at)."""
    r, theta, radius = (float(x) for x in estimate[2:])
    centre = r * np.array([np.cos(theta), np.sin(theta)])
    dist = np.linalg.norm(positions - centre, axis=-1)
    return {
        "demo_positions_inside": int(np.sum(dist < radius)),
        "radius_over_init": radius / init["obstacle_radius"],
        "centre_min_demo_distance": float(dist.min()),
        "centre_outside_visited": bool(dist.min() > step_size),
    }


def judge_transfer(cfg: Config, reward, reward_params, train_demos, seed: int) -> dict:
    """Fresh PPO agents (`transfer.pointmass`) on the recovered reward in the transfer arena; normalised against
    that arena's expert and a random policy. The reward is rescaled by the judge's one rule on the stage's demos."""
    tcfg, ppo_cfg = cfg.transfer.pointmass, judge_ppo(cfg, "pointmass")
    spec, params = _set_params(cfg, "transfer")
    k_train, k_eval = jax.random.split(judge_key(seed, "test"))
    factor = judge_factor(reward, reward_params, train_demos) if tcfg.reward_rule == "true_mean_abs" else 1.0
    scaled = (reward_params, jnp.asarray(factor, jnp.float32))
    agents, _ = train_on_reward(spec, params, Rescaled(reward), scaled, ppo_cfg, tcfg.num_updates, k_train, tcfg.seeds)
    heldout = _demos(cfg, "transfer", "heldout")
    returns, ces = evaluate_agents(spec, params, ppo_cfg, agents, k_eval, cfg.evaluation.episodes, heldout)
    expert_r, random_r = transfer_reference()
    return {
        "return": float(returns.mean()),
        "return_per_ppo_seed": returns.tolist(),
        "normalized_return": normalized_return(float(returns.mean()), random_r, expert_r),
        "cross_entropy": float(np.mean(ces)),
        "judge_env_steps": int(tcfg.seeds * tcfg.num_updates * ppo_cfg.steps_per_update),
        "judge_reward_factor": factor,
        "expert_return": expert_r,
        "random_return": random_r,
    }


def fitness_check(evil, state, truth_genome, num_inner, keys: int = 4) -> dict:
    """The fitness of the final estimate and of the true leaves, trained from the same keys at the final k: can
    the fitness tell the truth from the estimate at all? (Lower is better.)"""
    pop = jax.tree.map(lambda a, b: jnp.stack([a, b]), evil.mean_genome(state), truth_genome)
    fits = np.stack(
        [
            np.asarray(evil.evaluate_population(state, pop, jax.random.PRNGKey(10_000 + i), num_inner)[0])
            for i in range(keys)
        ]
    )
    diff = fits[:, 1] - fits[:, 0]
    return {
        "estimate_fitness": float(fits[:, 0].mean()),
        "truth_fitness": float(fits[:, 1].mean()),
        "truth_minus_estimate": float(diff.mean()),
        "truth_minus_estimate_se": float(diff.std(ddof=1) / np.sqrt(keys)) if keys > 1 else float("nan"),
    }


def make_recovery_evil(ecfg, spec, demos, base, init: dict, model_weight: float = 0.0):
    """EvIL whose one genome is the reward (`ecfg.reward`) and the obstacle leaves, started at `init` (env units):
    `evil.recovery`'s hooks of `evil.es`, members trained in `base` with their own obstacle. `model_weight` > 0 adds
    the known simulator's one-step error on the demos' transitions to the fitness (`evil.transitions`)."""
    from evil.es import make_evil
    from evil.fitness import select_fitness

    reward = ecfg.reward.build(spec)
    options = {}
    if model_weight > 0:
        base_fitness = select_fitness(ecfg.fitness, ecfg.l1_lambda, spec.discrete)
        options["fitness_fn"] = transitions.with_transition_error(base_fitness, transition_error_fn(), model_weight)
    return make_evil(
        ecfg,
        spec,
        demos,
        base,
        init_genome=recovery.make_pointmass_init_genome(reward, init),
        genome_to_env_params=recovery.pointmass_genome_to_env_params,
        **options,
    )


def demo_data(demos, base) -> dict:
    """The demos as `evil.transitions`' `data` (the arrays `evil.es` hands its fitness), in the set's env params."""
    return {**{k: jnp.asarray(getattr(demos, k)) for k in ("obs", "actions", "next_obs", "mask")}, "env_params": base}


def transition_errors(genomes: dict, demos, base) -> dict:
    """`transition_error_<name>` of each genome on the demos (whatever the fitness used): the estimate beside the
    truth's (0: the truth predicts every demo step) and the search's start."""
    data, error = demo_data(demos, base), jax.jit(transition_error_fn())
    return {f"transition_error_{name}": float(error(g, data)) for name, g in genomes.items()}


def transition_error_fn():
    """error(genome, data): the Pointmass simulator's one-step error on the demos at the genome's obstacle."""
    return transitions.transition_error(transitions.pointmass_step_error, recovery.pointmass_genome_to_env_params)


def run_seed(experiment: str, cfg: Config, root: Path, seed: int) -> dict:
    from evil.runner import train_evil

    rcfg, ecfg = cfg.recovery.pointmass, evil_config(cfg)
    spec, base = _set_params(cfg, experiment)
    demos = _demos(cfg, experiment, "demos")
    init, truth = inits(cfg), truths(cfg, experiment)
    evil = make_recovery_evil(ecfg, spec, demos, base, init, rcfg.model_weight)
    observed_goal = jnp.asarray([cfg.envs.pointmass.goal_x, cfg.envs.pointmass.goal_y], jnp.float32)
    estimate_of = jax.jit(lambda g: recovery.pointmass_estimates(evil.reward, g, rcfg.reward, observed_goal, GRID))
    history: list[np.ndarray] = []
    bar = Progress(ecfg.generations, f"underspecified@{experiment} seed {seed}")

    def on_chunk(done, rows, state):
        history.append(np.asarray(estimate_of(evil.mean_genome(state))))
        bar.update(done, f"fitness {float(rows['mean_fitness'][-1]):.3f} k={int(rows['k'][-1])}")

    start = time.time()
    state, hist = train_evil(
        ecfg, spec, demos, jax.random.PRNGKey(seed), ecfg.generations, evil=evil, on_chunk=on_chunk
    )
    wall = time.time() - start
    genome = evil.mean_genome(state)
    estimate = np.asarray(estimate_of(genome))
    params = {}
    for i, name in enumerate(NAMES):
        abs_err, rel_err = _errors(name, truth[name], float(estimate[i]))
        low, high = recovery.POINTMASS_RANGES[name]
        params[name] = dict(truth=truth[name], estimate=float(estimate[i]), init=float(init[name]))
        params[name].update(abs_error=abs_err, rel_error=rel_err, low=low, high=high)
    truth_leaves = {k: (init[k] if v is None else v) for k, v in truth.items()}  # no centre truth: keep the init's
    truth_g = recovery.truth_genome(genome, rcfg.reward, truth_leaves)
    metrics = {
        "wall_s": wall,
        "env_steps": int(hist["env_steps"][-1]),
        "final_mean_fitness": float(hist["mean_fitness"][-1]),
        "final_true_reward_fitness": float(hist["true_fitness"][-1]),
        "final_null_fitness": float(hist["null_fitness"][-1]),
        **fitness_check(evil, state, truth_g, hist["k"][-1]),
        **transition_errors(
            {"estimate": genome, "truth": truth_g, "init": recovery.truth_genome(genome, rcfg.reward, init)},
            demos,
            base,
        ),
    }
    if experiment == "obstacle":
        centre = lambda r, t: r * np.array([np.cos(t), np.sin(t)])
        metrics["centre_error"] = float(
            np.linalg.norm(centre(*estimate[2:4]) - centre(truth["obstacle_r"], truth["obstacle_theta"]))
        )
        metrics["goal_error"] = float(np.linalg.norm(estimate[:2] - [truth["goal_x"], truth["goal_y"]]))
        metrics["transfer"] = judge_transfer(cfg, evil.reward, genome["reward"], demos, seed)
    else:
        metrics.update(out_of_way(estimate, init, _positions(demos), float(base.step_size)))
    save_params(root / DATA / "underspecified" / experiment / f"seed{seed}" / "reward.msgpack", genome["reward"])
    field_ = recovery.reward_on_grid(evil.reward, genome["reward"], observed_goal, GRID)
    trajectory = {
        "seed": np.full(len(history), seed),
        "generation": np.arange(1, len(history) + 1),
        **{n: np.asarray([h[i] for h in history]) for i, n in enumerate(NAMES)},
        "mean_fitness": np.asarray(hist["mean_fitness"]),
    }
    print(f"underspecified@{experiment} seed {seed}: estimate {np.round(estimate, 3)} {metrics}", file=sys.stderr)
    return dict(
        seed=seed,
        params=params,
        metrics=metrics,
        history=np.stack(history),
        reward_field=np.asarray(field_),
        estimate=estimate,
        trajectory=trajectory,
    )


def _mean(results: list[dict], name: str, truth) -> dict:
    values = np.array([r["params"][name]["estimate"] for r in results])
    # theta: the circular mean, so seeds either side of +-pi do not average to 0
    circular = name == "obstacle_theta"
    est = float(np.angle(np.mean(np.exp(1j * values)))) if circular else float(values.mean())
    se = float(values.std(ddof=1) / np.sqrt(len(values))) if len(values) > 1 else float("nan")
    return {"estimate": est, "se": se, "truth": truth, "abs_error": _errors(name, truth, est)[0]}


def write_results(experiment: str, cfg: Config, results: list[dict], root: Path) -> None:
    out = root / RESULTS / "underspecified" / experiment
    truth, init = truths(cfg, experiment), inits(cfg)
    seeds_doc = [{"seed": r["seed"], "params": r["params"]} for r in results]
    mean = {n: _mean(results, n, truth[n]) for n in NAMES}
    save_json(
        out / "recovered.json",
        dict(
            stage="underspecified",
            experiment=experiment,
            params=list(NAMES),
            seeds=seeds_doc,
            mean=mean,
            reward=cfg.recovery.pointmass.reward,
        ),
    )
    save_csv(
        out / "trajectory.csv",
        {k: np.concatenate([r["trajectory"][k] for r in results]) for k in results[0]["trajectory"]},
    )
    demos = _demos(cfg, experiment, "demos")
    xy = np.where(np.asarray(demos.mask, bool)[..., None], np.asarray(demos.obs)[..., :2], np.nan)
    goal = np.array([cfg.envs.pointmass.goal_x, cfg.envs.pointmass.goal_y], np.float32)
    grid = np.asarray(recovery.arena_grid(GRID))
    gx, gy = np.meshgrid(grid, grid)
    obstacle_true = [0.0, 0.0, 0.0] if experiment == "no-obstacle" else [truth[k] for k in recovery.OBSTACLE_PARAMS]
    save_npz(
        out / "arena.npz",
        grid_x=grid.astype(np.float32),
        grid_y=grid.astype(np.float32),
        reward_true=(-np.hypot(gx - goal[0], gy - goal[1])).astype(np.float32),
        reward_learned=np.stack([r["reward_field"] for r in results]).astype(np.float32),
        seeds=np.array([r["seed"] for r in results], np.int32),
        demo_xy=xy.astype(np.float32),
        goal_true=goal,
        obstacle_true=np.array(obstacle_true, np.float32),
        estimates=np.stack([r["estimate"] for r in results]).astype(np.float32),
        inits=np.array([init[n] for n in NAMES], np.float32),
        history=np.stack([r["history"] for r in results]).astype(np.float32),
    )
    recovery_rows = [
        dict(
            stage="underspecified",
            experiment=experiment,
            seed=r["seed"],
            param=n,
            truth=p["truth"],
            estimate=p["estimate"],
            abs_error=p["abs_error"],
            rel_error=p["rel_error"],
        )
        for r in results
        for n, p in r["params"].items()
    ]
    rows, metrics = [], {"experiment": experiment, "reward": cfg.recovery.pointmass.reward}
    for r in results:
        m = r["metrics"]
        metrics[f"seed{r['seed']}"] = m
        if "transfer" in m:
            t = m["transfer"]
            rows.append(
                summary_row(
                    stage="underspecified",
                    env="pointmass",
                    method="evil",
                    variant="obstacle",
                    seed=r["seed"],
                    dynamics="test",
                    normalized_return=t["normalized_return"],
                    cross_entropy=t["cross_entropy"],
                    env_steps=m["env_steps"],
                    wall_s=m["wall_s"],
                    **{"return": t["return"]},
                )
            )
    metrics["mean"] = {n: v for n, v in mean.items()}
    metrics["wall_s"] = float(sum(r["metrics"]["wall_s"] for r in results))
    save_json(out / "metrics.json", metrics)
    write_stage_summary(out / "summary_rows.json", rows, recovery_rows)


def run(experiment: str, cfg: Config) -> None:
    check_inputs(experiment, cfg)
    staging = Staging(f"underspecified/{experiment}")
    # What a seed reads: the recovery sets' demos and the transfer arena's references (experts@pointmass).
    inputs = [DATA / "experts" / "pointmass", RESULTS / "experts" / "pointmass"]
    store = TaskStore.open("underspecified", experiment, cfg, inputs=inputs)
    results = map_resumable(functools.partial(run_seed, experiment, cfg), cfg.seeds, store, with_files=True)
    store.copy_files(cfg.seeds, staging.root)
    write_results(experiment, cfg, results, staging.root)
    staging.commit()
    store.clear()


def main(argv=None):
    run_main(run, "underspecified", EXPERIMENTS, argv)


if __name__ == "__main__":
    main()
