"""Stage `family@<env>`: an env's validation and test families of dynamics, and each member's references.

For every member of both halves (evil.families, config `families.<env>`): the return of a uniform random policy
(the floor), of the env's oracle where it has one (Gridworld's BFS planner, Reacher's inverse kinematics with
time-optimal braking, Pointmass's; `evil.family_judge.family_oracle`), and of the true-reward
judge, i.e. the transfer judge's fresh PPO agents trained on the env's own reward in that member (the ceiling a
recovered reward is held to). A member's reference (normalised return 1) is its oracle, else its true-reward judge.
Writes results/family/<env>/{members.json, summary_rows.json (family rows of method true_reward), metrics.json,
paths.npz} (paths: one episode of the true-reward judge per member, `pipeline.family.paths_of`).
Both halves run at once, one process each, each kept as it finishes (`pipeline.resumable`: a killed stage resumes
with the half it lacks); the stage's files are moved into place together.
"""

from __future__ import annotations

import functools
import time

import jax
import numpy as np

from evil.config import Config
from evil.contract import FAMILIES, family_row, summary_doc
from evil.envs import gridworld, make_env_from_config, reacher
from evil.evaluate import normalized_return
from evil.families import PARAM, describe, make_family, stack
from evil.family_judge import evaluate_family, reference_family, train_family
from evil.io import save_json, save_npz
from pipeline.common import RESULTS, Staging, run_main
from pipeline.judge import judge_ppo
from pipeline.resumable import TaskStore, map_resumable

FAMILY_ENVS = ("gridworld", "reacher")  # the envs whose methods (EvIL, BC, AIRL) have a reward to judge
# A family judgement's key: its seed plus the offset of its half (the transfer judges use 1000-3000), the member
# folded in (evil.family_judge): every method's agents and the true-reward judge's share keys member by member.
FAMILY_KEY_OFFSETS = {"val": 4000, "test": 5000}
REFERENCE_KEY_OFFSET = 6000  # the random policy's and the oracle's episodes


def family_key(seed: int, half: str) -> jax.Array:
    return jax.random.PRNGKey(FAMILY_KEY_OFFSETS[half] + seed)


def family_of(cfg: Config, env: str, half: str):
    """(spec, family, stacked params, horizon) of `env`'s `half` under `cfg`."""
    spec = make_env_from_config(cfg.envs, env)
    family = make_family(spec, getattr(cfg.families, env), half)
    stacked, horizon = stack(family)
    return spec, family, stacked, horizon


def judge_settings(cfg: Config, env: str) -> dict:
    fcfg = getattr(cfg.families, env)
    return {"num_updates": fcfg.num_updates, "seeds": fcfg.seeds, "episodes": cfg.evaluation.episodes}


def paths_of(env: str, obs: np.ndarray, mask: np.ndarray) -> dict[str, np.ndarray]:
    """One episode per member [members, T, obs] -> what the dashboard draws. Gridworld: the agent's (row, col) per
    step (-1 once the episode has ended) and the two goals at its start; Reacher: the fingertip's (x, y) per step
    (NaN once ended) and the goal."""
    if env == "gridworld":
        decoded = jax.vmap(jax.vmap(gridworld.decode_obs))(obs)
        agent = np.where(mask[..., None], np.asarray(decoded["agent"]), -1).astype(np.int32)
        goals = np.stack([np.asarray(decoded["goal1"])[:, 0], np.asarray(decoded["goal2"])[:, 0]], axis=1)
        return {"agent": agent, "goals": goals.astype(np.int32)}
    tip = np.where(mask[..., None], np.asarray(reacher.fingertip_xy(obs)), np.nan).astype(np.float32)
    return {"fingertip": tip, "goal": np.asarray(reacher.goal_xy(obs[:, 0]), np.float32)}


def rows_of(stage, env, method, half, family, seed, returns, references, randoms) -> list[dict]:
    """One family row per member: `returns[m]` of `method`'s `seed`, normalised against the member's references."""
    return [
        family_row(
            stage=stage,
            env=env,
            method=method,
            family=half,
            member=m.index,
            seed=seed,
            param=family.param,
            value=m.value,
            normalized_return=normalized_return(float(r), float(lo), float(hi)),
            reference_return=float(hi),
            random_return=float(lo),
            **{"return": float(r)},
        )
        for m, r, hi, lo in zip(family.members, returns, references, randoms, strict=True)
    ]


def spread(values) -> dict:
    """Median and interquartile range (what the claims and the dashboard report over a family's members)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if not len(v):
        return {"median": None, "q25": None, "q75": None, "members": 0}
    q25, med, q75 = np.percentile(v, [25, 50, 75])
    return {"median": float(med), "q25": float(q25), "q75": float(q75), "members": int(len(v))}


def reference_half(env: str, cfg: Config, half: str) -> dict:
    """One half's references: random and oracle returns, the true-reward judge's returns and its paths."""
    start = time.time()
    spec, family, stacked, horizon = family_of(cfg, env, half)
    fcfg, ppo_cfg = getattr(cfg.families, env), judge_ppo(cfg, env)
    episodes = cfg.evaluation.episodes
    randoms, oracles = reference_family(spec, stacked, horizon, jax.random.PRNGKey(REFERENCE_KEY_OFFSET), episodes)
    k_train, k_eval = jax.random.split(family_key(0, half))
    agents = train_family(stacked, spec.env, None, None, ppo_cfg, fcfg.num_updates, k_train, fcfg.seeds)
    returns, obs, mask = evaluate_family(spec, stacked, horizon, ppo_cfg, agents, k_eval, episodes)
    true_reward = returns.mean(axis=1)
    references = oracles if np.isfinite(oracles).all() else true_reward
    print(
        f"family@{env} {half}: {len(family.members)} members, true-reward judge median return "
        f"{np.median(true_reward):.3f} (random {np.median(randoms):.3f}) in {time.time() - start:.0f} s",
        flush=True,
    )
    return {
        "random": randoms,
        "oracle": oracles,
        "true_reward": true_reward,
        "reference": references,
        "paths": paths_of(env, obs[:, 0], mask[:, 0]),
        "wall_s": time.time() - start,
    }


def run(env: str, cfg: Config) -> None:
    store = TaskStore.open("family", env, cfg)
    halves = map_resumable(functools.partial(reference_half, env, cfg), FAMILIES, store)
    members, rows, metrics, paths = {}, [], {}, {}
    has_oracle = bool(np.isfinite(halves[0]["oracle"]).all())
    for half, h in zip(FAMILIES, halves, strict=True):
        _, family, _, _ = family_of(cfg, env, half)
        records = describe(family)
        columns = (records, h["random"], h["oracle"], h["true_reward"], h["reference"])
        for rec, lo, orc, tr, ref in zip(*columns, strict=True):
            rec.update(
                random_return=float(lo),
                oracle_return=float(orc) if np.isfinite(orc) else None,
                true_reward_return=float(tr),
                reference_return=float(ref),
            )
        members[half] = records
        half_rows = rows_of(
            "family", env, "true_reward", half, family, 0, h["true_reward"], h["reference"], h["random"]
        )
        rows += half_rows
        metrics[half] = {"true_reward": spread([r["normalized_return"] for r in half_rows]), "wall_s": h["wall_s"]}
        paths.update({f"{half}_seed0_{k}": v for k, v in h["paths"].items()})
    staging = Staging(f"family/{env}")
    out = staging.root / RESULTS / "family" / env
    doc = {
        "env": env,
        "param": PARAM[env],
        "reference": "oracle" if has_oracle else "true_reward",
        "judge": judge_settings(cfg, env),
        **members,
    }
    save_json(out / "members.json", doc)
    save_npz(out / "paths.npz", **paths)
    save_json(out / "metrics.json", metrics)
    save_json(out / "summary_rows.json", summary_doc([], family=rows))
    staging.commit()
    store.clear()


def main(argv=None):
    run_main(run, "family", FAMILY_ENVS, argv)


if __name__ == "__main__":
    main()
