"""Stage `experts@<env>`: train PPO experts on the train and the test dynamics, roll out demonstrations.

Writes, for each dynamics `d` in (train, val, test):
  data/experts/<env>/{d}_agent.msgpack         the expert (flax msgpack of `evil.ppo.Agent`)
  data/experts/<env>/{d}_demos.{npz,json}      demonstrations (expert's stochastic policy)
  data/experts/<env>/{d}_demos_n<k>.{npz,json} smaller demo sets (`demo_subsets`, e.g. one trajectory)
  data/experts/<env>/{d}_heldout.{npz,json}    held-out expert rollouts for evaluation
  results/experts/<env>/curve_{d}.csv          PPO training curve (update, env_steps, true_return)
and results/experts/<env>/{metrics.json, trajectories.npz, summary_rows.json}. The environment-recovery stages'
demo sets (`RECOVERY_SETS`: pointmass `obstacle`, `no-obstacle` (fixed goal, the truth obstacle / none) and
`transfer` (the transfer arena's expert), cartpole `gravity` at `recovery.cartpole.gravity`) are made the same way
under their own names and keys; their metrics go to results/experts/<env>/recovery_sets.json, so the files above
do not change with them. The workers write under a staging
folder; the stage moves every file into place once all dynamics are done (`pipeline.common.Staging`), so an
interrupted stage leaves no new demos beside old expert metrics.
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

from evil import oracles, recovery
from evil.checkpoint import checkpoint_file, fingerprint
from evil.config import Config
from evil.demos import env_params_to_dict, policy_act_fn, rollout, save_demos, train_expert
from evil.envs import DYNAMICS, ENV_NAMES, EnvSpec, cartpole, make_env_from_config
from evil.envs import pointmass as pm
from evil.evaluate import demos_cross_entropy, random_act_fn, summarize
from evil.io import save_csv, save_json, save_npz, save_params
from evil.oracles import oracle_act_fn
from evil.ppo import make_policy
from pipeline.common import (
    DATA,
    RESULTS,
    Progress,
    Staging,
    config_seed,
    map_seeds,
    run_main,
    summary_row,
    write_stage_summary,
)


def _returns_and_steps(spec, env_params, act_fn, key, episodes):
    traj = jax.jit(lambda k: rollout(spec.env, env_params, act_fn, k, episodes))(key)
    returns = np.asarray((traj.rewards * traj.mask).sum(1))
    steps = np.asarray(traj.mask.sum(1))
    return returns, steps


def gridworld_demo_quality(spec: EnvSpec, env_params, policy, agent, demos) -> dict:
    """Fraction of demo actions that are BFS-optimal, and the expert's mean policy entropy on demo states."""
    obs, act, _ = demos.flat()
    distances = oracles.bfs_distances(env_params.walls)
    masks = jax.vmap(lambda o: oracles.optimal_action_mask(o, env_params, distances))(jnp.asarray(obs))
    optimal = np.asarray(masks[jnp.arange(len(act)), jnp.asarray(act)])
    entropy = jax.vmap(lambda o: policy(agent, o).entropy())(jnp.asarray(obs))
    return {"optimal_action_fraction": float(optimal.mean()), "policy_entropy": float(np.mean(entropy))}


def trajectories_for_app(spec: EnvSpec, demos_by_dyn: dict, params_by_dyn: dict, limit: int = 20) -> dict:
    """Positions per step, ready to draw (the app never decodes observations itself)."""
    out = {}
    for dyn, demos in demos_by_dyn.items():
        obs, mask = np.asarray(demos.obs[:limit]), np.asarray(demos.mask[:limit])
        params = params_by_dyn[dyn]
        if spec.name == "gridworld":
            size = int(np.asarray(params.walls).shape[0])
            grid = obs.reshape(obs.shape[:2] + (size, size, 4))
            agent = np.stack(np.unravel_index(grid[..., 1].reshape(obs.shape[:2] + (-1,)).argmax(-1), (size, size)), -1)
            first = grid[:, 0]
            goals = np.stack(
                [
                    np.stack(np.unravel_index(first[..., c].reshape(len(first), -1).argmax(-1), (size, size)), -1)
                    for c in (2, 3)
                ],
                axis=1,
            )
            out[f"{dyn}_walls"] = np.asarray(params.walls, bool)
            out[f"{dyn}_agent"] = np.where(mask[..., None], agent, -1).astype(np.int32)
            out[f"{dyn}_goals"] = goals.astype(np.int32)
        elif spec.name == "pointmass":
            out[f"{dyn}_xy"] = np.where(mask[..., None], obs[..., :2], np.nan).astype(np.float32)
            out[f"{dyn}_goal"] = obs[:, 0, 2:4].astype(np.float32)
            centre = np.asarray(pm.obstacle_centre(params))
            out[f"{dyn}_obstacle"] = np.array([centre[0], centre[1], float(params.obstacle_radius)], np.float32)
    return out


# A dynamics' key is fold_in(seed, KEY_INDEX[d]): fixed per dynamics, so adding one never moves another's expert.
KEY_INDEX = {"train": 0, "test": 1, "val": 2, "obstacle": 3, "no-obstacle": 4, "transfer": 5, "gravity": 6}
RECOVERY_SETS = {"pointmass": ("obstacle", "no-obstacle", "transfer"), "cartpole": ("gravity",)}


def expert_sets(env_name: str) -> tuple[str, ...]:
    """Every set `experts@<env>` makes: the dynamics, then the recovery stages' sets."""
    return tuple(DYNAMICS) + RECOVERY_SETS.get(env_name, ())


def set_env_params(spec: EnvSpec, cfg: Config, name: str):
    """The EnvParams a set's expert acts in: a dynamics' own, or a recovery set's (`evil.recovery`)."""
    if name in DYNAMICS:
        return spec.params(name)
    if spec.name == "pointmass":
        return recovery.pointmass_set_params(spec.train_params, cfg.envs.pointmass, name)
    return cartpole.with_gravity(spec.train_params, cfg.recovery.cartpole.gravity)


def expert_for_dynamics(env_name: str, cfg: Config, index: int, root: Path = Path()) -> dict:
    """One set (`expert_sets(env)[index]`: a dynamics or a recovery set) of `experts@<env>`: train the expert
    (checkpointed), write its agent, curve and demonstrations (under `root`: the stage's staging folder), and
    measure it. Returns its metrics, summary rows and the app's demos."""
    dyn = expert_sets(env_name)[index]
    ecfg = getattr(cfg.experts, env_name)
    spec = make_env_from_config(cfg.envs, env_name)
    ppo_cfg = ecfg.ppo
    policy = make_policy(ppo_cfg, spec.action_dim, spec.discrete)
    seed = config_seed(cfg)
    data_dir, res_dir = root / DATA / "experts" / env_name, root / RESULTS / "experts" / env_name
    episodes = cfg.evaluation.episodes
    env_params = set_env_params(spec, cfg, dyn)
    key = jax.random.fold_in(jax.random.PRNGKey(seed), KEY_INDEX[dyn])
    k_train, k_demo, k_held, k_eval = jax.random.split(key, 4)
    start = time.time()
    fp_parts = [dataclasses.asdict(ecfg), dataclasses.asdict(getattr(cfg.envs, env_name)), seed, dyn]
    if dyn == "gravity":  # the one set whose truth lives outside envs.<env> (pointmass's sets: envs.pointmass)
        fp_parts.append(cfg.recovery.cartpole.gravity)
    fp = fingerprint(*fp_parts)
    bar = Progress(ecfg.num_updates, f"experts@{env_name} {dyn}")
    agent, curve = train_expert(
        ppo_cfg,
        spec.env,
        env_params,
        k_train,
        ecfg.num_updates,
        chunk=ecfg.chunk,
        checkpoint=checkpoint_file(f"experts/{env_name}/{dyn}", fp),
        on_resume=lambda done: print(
            f"resuming experts@{env_name} {dyn} from its checkpoint at update {done}", file=sys.stderr
        ),
        on_chunk=lambda s, done: bar.update(
            done, f"return {np.nanmean(np.asarray(s['metrics']['true_return'][max(done - 5, 0) : done])):.3f}"
        ),
    )
    train_s = time.time() - start
    save_params(data_dir / f"{dyn}_agent.msgpack", agent)
    save_csv(
        res_dir / f"curve_{dyn}.csv",
        {
            "update": np.arange(1, ecfg.num_updates + 1),
            "env_steps": curve["env_steps"],
            "true_return": curve["true_return"],
        },
    )
    act = policy_act_fn(policy, agent)
    demos = jax.jit(lambda k: rollout(spec.env, env_params, act, k, ecfg.demos))(k_demo)
    heldout = jax.jit(lambda k: rollout(spec.env, env_params, act, k, ecfg.heldout))(k_held)
    expert_r, expert_steps = _returns_and_steps(spec, env_params, act, k_eval, episodes)
    random_r, _ = _returns_and_steps(spec, env_params, random_act_fn(spec.env, env_params), k_eval, episodes)
    meta = dict(
        env=env_name,
        dynamics=dyn,
        env_params=env_params_to_dict(env_params),
        expert_return=float(expert_r.mean()),
        seed=seed,
    )
    save_demos(data_dir / f"{dyn}_demos", demos, kind="demos", **meta)
    save_demos(data_dir / f"{dyn}_heldout", heldout, kind="heldout", **meta)
    for n in ecfg.demo_subsets:
        save_demos(data_dir / f"{dyn}_demos_n{n}", demos.subset(n), kind="demos", **meta)
    heldout_ce = float(jax.jit(lambda a, d: demos_cross_entropy(policy, a, d))(agent, heldout))
    m = {
        "expert_return": float(expert_r.mean()),
        "expert_return_se": summarize(expert_r)["se"],
        "random_return": float(random_r.mean()),
        "expert_steps": float(expert_steps.mean()),
        "heldout_cross_entropy": heldout_ce,
        "demo_return": float(demos.returns.mean()),
        "train_s": train_s,
        "env_steps": int(ecfg.num_updates * ppo_cfg.steps_per_update),
    }
    if ecfg.convergence_check and dyn in ("train", "test"):  # the claim is about the train and test experts
        longer, _ = train_expert(ppo_cfg, spec.env, env_params, k_train, 2 * ecfg.num_updates)
        longer_r, _ = _returns_and_steps(spec, env_params, policy_act_fn(policy, longer), k_eval, episodes)
        m["longer_run_return"] = float(longer_r.mean())
    oracle = oracle_act_fn(spec, env_params)
    if oracle is not None:
        oracle_r, oracle_steps = _returns_and_steps(spec, env_params, oracle, k_eval, episodes)
        m.update(
            oracle_return=float(oracle_r.mean()),
            oracle_steps=float(oracle_steps.mean()),
            return_over_oracle=float(expert_r.mean() / max(oracle_r.mean(), 1e-8)),
            steps_over_oracle=float(expert_steps.mean() / max(oracle_steps.mean(), 1e-8)),
        )
    if spec.name == "gridworld":
        m.update(gridworld_demo_quality(spec, env_params, policy, agent, demos))
    common = dict(stage="experts", env=env_name, variant="", seed=seed, dynamics=dyn, wall_s=train_s)
    if dyn not in DYNAMICS:  # a recovery set: its metrics go to recovery_sets.json, it has no summary rows
        print(f"{env_name}/{dyn}: " + ", ".join(f"{k}={v:.4g}" for k, v in m.items()))
        return {"metrics": m, "rows": [], "demos": jax.device_get(demos)}
    rows = [
        summary_row(
            **common,
            method="expert",
            normalized_return=1.0,
            cross_entropy=heldout_ce,
            env_steps=m["env_steps"],
            **{"return": m["expert_return"]},
        ),
        summary_row(
            **common,
            method="random",
            normalized_return=0.0,
            cross_entropy=float(np.log(spec.action_dim)) if spec.discrete else float("nan"),
            env_steps=0,
            **{"return": m["random_return"]},
        ),
    ]
    print(f"{env_name}/{dyn}: " + ", ".join(f"{k}={v:.4g}" for k, v in m.items()))
    return {"metrics": m, "rows": rows, "demos": jax.device_get(demos)}


def run(env_name: str, cfg: Config) -> None:
    """Both dynamics, side by side in worker processes (`pipeline.common.map_seeds`), then the stage's files."""
    spec = make_env_from_config(cfg.envs, env_name)
    params_by_dyn = {d: spec.params(d) for d in DYNAMICS}  # checked before any work, as are the config's values
    sets = expert_sets(env_name)
    staging = Staging(f"experts/{env_name}")
    res_dir = staging.root / RESULTS / "experts" / env_name
    results = map_seeds(functools.partial(expert_for_dynamics, env_name, cfg, root=staging.root), range(len(sets)))
    by_dyn = dict(zip(DYNAMICS, results[: len(DYNAMICS)], strict=True))
    extra = dict(zip(sets[len(DYNAMICS) :], results[len(DYNAMICS) :], strict=True))
    sets_meta = {
        n: {**r["metrics"], "env_params": env_params_to_dict(set_env_params(spec, cfg, n))} for n, r in extra.items()
    }
    # Written for every env (a DVC output of each experts@ stage); an env without recovery sets lists none.
    save_json(res_dir / "recovery_sets.json", {"env": env_name, "seed": config_seed(cfg), **sets_meta})
    metrics = {"env": env_name, "seed": config_seed(cfg), **{d: r["metrics"] for d, r in by_dyn.items()}}
    demos_by_dyn = {d: r["demos"] for d, r in by_dyn.items()}
    save_npz(res_dir / "trajectories.npz", **trajectories_for_app(spec, demos_by_dyn, params_by_dyn))
    save_json(res_dir / "metrics.json", metrics)
    write_stage_summary(res_dir / "summary_rows.json", [row for r in by_dyn.values() for row in r["rows"]])
    staging.commit()


def main(argv=None):
    run_main(run, "experts", ENV_NAMES, argv)


if __name__ == "__main__":
    main()
