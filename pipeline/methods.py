"""The methods of stages `online` and `transfer`, one table: `METHODS[name] = Method(seed, judge_saved)`.

`seed(env, cfg, seed) -> SeedResult` runs one seed of `online@<env>-<name>` on the train dynamics: fit, save what
was recovered under data/online/<env>-<name>/seed<s>/, judge it (`pipeline.judge`, key `judge_key(seed,
"train")`) and return the seed's metrics, summary row and curves for the stage to merge. `judge_saved` is how
`transfer@<env>-<name>` judges what the seed saved: a reward by fresh PPO agents, a policy directly. Adding a
method is one function and one entry.

EvIL trains the ES around PPO (checkpointed, with restarts). BC fits the judges' network to the train demos with
early stopping on a held-out split. AIRL (Fu et al. 2018) recovers a state-only g; with
`baselines.<env>.airl.match_evil_budget` it gets the environment steps EvIL consumed for the same seed (read from
results/online/<env>-evil/metrics.json).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import jax
import numpy as np

from evil.baselines import env_steps_budget, make_airl, make_bc
from evil.baselines.airl import g_network
from evil.checkpoint import CHECKPOINTS, file_digest, fingerprint
from evil.config import Config
from evil.envs import make_env_from_config
from evil.io import load_json, save_params, save_reward
from pipeline.common import DATA, RESULTS, Progress, judged_row
from pipeline.judge import (
    airl_config,
    bc_config,
    demos_of,
    judge_key,
    judge_policy,
    judge_ppo,
    judge_reward,
    judge_saved_reward,
    write_reward_maps,
)


@dataclass(frozen=True)
class SeedResult:
    """One seed of an online method: its `metrics.json` entry, its summary row and its curves (CSV columns)."""

    metrics: dict
    row: dict
    curves: dict[str, np.ndarray]


def _result(env: str, method: str, seed: int, judged: dict, env_steps, wall: float, extra: dict, curves) -> SeedResult:
    return SeedResult(
        metrics={**judged, "env_steps": env_steps, "wall_s": wall, **extra},
        row=judged_row("online", env, method, seed, "train", judged, env_steps, wall),
        curves=curves,
    )


def _steps(seed: int, n: int, env_steps, cross_entropy, true_return, **more) -> dict[str, np.ndarray]:
    """A baseline's curves: one row per epoch (BC) or iteration (AIRL)."""
    base = {"seed": np.full(n, seed), "step": np.arange(1, n + 1), "env_steps": env_steps}
    return {**base, "cross_entropy": cross_entropy, "true_return": true_return, **more}


# ---------------------------------------------------------------------------------------------------- EvIL

_BUILT: dict = {}  # per process: (env, EvIL config) -> (spec, demos, compiled EvIL), reused by its next seed
EVIL_DIAGNOSTICS = (
    "mean_fitness",
    "fitness_min",
    "fitness_max",
    "fitness_std",
    "true_fitness",
    "null_fitness",
    "true_heldout_ce",
    "null_heldout_ce",
    "mean_true_return",
    "true_reward_return",
    "k",
    "l1_after",
)


def _evil_for(env: str, cfg: Config):
    from evil.es import make_evil

    ecfg = getattr(cfg.evil, env)
    key = (env, repr(ecfg), repr(getattr(cfg.envs, env)))
    if key not in _BUILT:
        spec = make_env_from_config(cfg.envs, env)
        demos = demos_of(spec, "train", "demos")
        heldout = demos_of(spec, "train", "heldout")  # the judge's held-out set: the diagnostics' CE off the fit
        _BUILT[key] = (spec, demos, make_evil(ecfg, spec, demos, spec.train_params, heldout=heldout))
    return _BUILT[key]


def evil_checkpoint(env: str, cfg: Config, seed: int) -> Path:
    """The seed's checkpoint: kept until the stage's outputs are in place (pipeline.online removes it)."""
    ecfg = getattr(cfg.evil, env)
    demos_file = DATA / "experts" / env / "train_demos.npz"
    env_cfg = dataclasses.asdict(getattr(cfg.envs, env))
    fp = fingerprint(dataclasses.asdict(ecfg), env_cfg, seed, file_digest(demos_file))
    return CHECKPOINTS / "online" / f"{env}-evil" / f"seed{seed}-{fp}"


def evil_seed(env: str, cfg: Config, seed: int, root: Path = Path()) -> SeedResult:
    """One seed of `online@<env>-evil`: train (checkpointed, resumable), save the reward and its maps (under
    `root`: the stage's staging folder), judge it."""
    from evil.runner import selection_scores, train_evil

    ecfg = getattr(cfg.evil, env)
    spec, demos, evil = _evil_for(env, cfg)
    out_data, out_res = root / DATA / "online" / f"{env}-evil", root / RESULTS / "online" / f"{env}-evil"
    key = jax.random.PRNGKey(seed)
    start = time.time()
    # Restarts: every start runs to the selection generation, then the kept one goes on.
    starts = ecfg.restarts.count
    total = ecfg.generations + (starts - 1) * min(ecfg.restarts.select_at, ecfg.generations)
    bar, progress = Progress(total, f"online@{env}-evil seed {seed}"), [0]

    def on_chunk(done, rows, state):
        progress[0] = done if starts == 1 else progress[0] + len(rows["k"])
        bar.update(progress[0], f"fitness {float(np.mean(rows['mean_fitness'][-1:])):.3f} k={int(rows['k'][-1])}")

    ckpt = evil_checkpoint(env, cfg, seed)
    state, hist = train_evil(ecfg, spec, demos, key, ecfg.generations, evil=evil, checkpoint=ckpt, on_chunk=on_chunk)
    wall = time.time() - start
    reward_params = evil.mean_genome(state)["reward"]
    save_reward(out_data / f"seed{seed}" / "reward", evil.reward, reward_params, env=env, method="evil", seed=seed)
    env_steps = int(hist["env_steps"][-1])
    judged = judge_reward(cfg, spec, spec.train_params, "train", evil.reward, reward_params, judge_key(seed, "train"))
    extra = {
        "final_mean_fitness": float(hist["mean_fitness"][-1]),
        "final_true_fitness": float(hist["true_fitness"][-1]),
        "final_null_fitness": float(hist["null_fitness"][-1]),
    }
    if starts > 1:
        scores = selection_scores(hist["start_fitness"], ecfg.restarts.window)
        extra.update(kept_start=int(hist["start"][0]), start_scores=[float(x) for x in scores])
    g = np.arange(1, len(hist["mean_fitness"]) + 1)
    curves = {
        "seed": np.full(len(g), seed),
        "step": g,  # the generation
        "cross_entropy": hist["mean_fitness"],  # of the ES mean's inner-loop agent on the demos
        "heldout_cross_entropy": hist["mean_heldout_ce"],  # the same agent's on the judge's held-out demos
        "true_return": hist["mean_true_return"],
        "env_steps": hist["env_steps"],
        **{k: hist[k] for k in EVIL_DIAGNOSTICS if k in hist},
        "fitness_std": np.std(np.asarray(hist["fitness"]), axis=-1),  # the members' spread, each generation
        "nonfinite_members": hist["nonfinite_members"],  # members whose fitness was NaN/inf (ranked last)
    }
    write_reward_maps(spec, evil.reward, reward_params, out_res / f"reward_maps_seed{seed}.npz", demos)
    result = _result(env, "evil", seed, judged, env_steps, wall, extra, curves)
    print(
        f"online@{env}-evil seed {seed}: "
        + ", ".join(f"{k}={v}" for k, v in result.metrics.items() if not isinstance(v, list)),
        file=sys.stderr,
    )
    return result


# ------------------------------------------------------------------------------------------------- BC, AIRL


def _done(target: str, seed: int, result: SeedResult) -> SeedResult:
    status = f"normalised return {result.metrics['normalized_return']:.3f}"
    Progress(1, f"online@{target} seed {seed}").update(1, status)
    return result


def bc_seed(env: str, cfg: Config, seed: int, root: Path = Path()) -> SeedResult:
    """One seed of `online@<env>-bc`: fit the policy, save it (under `root`), judge it directly."""
    spec = make_env_from_config(cfg.envs, env)
    demos = demos_of(spec, "train", "demos")
    seed_dir = root / DATA / "online" / f"{env}-bc" / f"seed{seed}"
    key = jax.random.PRNGKey(seed)
    start = time.time()
    # Blocking: a jitted call returns once dispatched, so the clock must wait for the result.
    agent, m = jax.block_until_ready(jax.jit(make_bc(bc_config(cfg, env), judge_ppo(cfg, env), spec))(key, demos))
    wall = time.time() - start
    save_params(seed_dir / "agent.msgpack", agent)
    judged = judge_policy(cfg, spec, spec.train_params, "train", seed_dir, judge_key(seed, "train"))
    n = int(m["epochs_run"])
    curves = _steps(
        seed,
        n,
        env_steps=np.zeros(n),  # BC never touches the environment
        cross_entropy=np.asarray(m["val_loss"])[:n],
        true_return=np.full(n, np.nan),
        train_loss=np.asarray(m["train_loss"])[:n],
    )
    extra = {"best_epoch": int(m["best_epoch"]), "best_val_loss": float(m["best_val_loss"])}
    return _done(f"{env}-bc", seed, _result(env, "bc", seed, judged, 0, wall, extra, curves))


def airl_seed(env: str, cfg: Config, seed: int, root: Path = Path()) -> SeedResult:
    """One seed of `online@<env>-airl`: fit g and the generator on EvIL's budget, save both (under `root`), judge g."""
    spec = make_env_from_config(cfg.envs, env)
    demos = demos_of(spec, "train", "demos")
    target = f"{env}-airl"
    seed_dir = root / DATA / "online" / target / f"seed{seed}"
    key = jax.random.PRNGKey(seed)
    start = time.time()
    evil_metrics = load_json(RESULTS / "online" / f"{env}-evil" / "metrics.json")
    evil_steps = evil_metrics.get(f"seed{seed}", {}).get("env_steps")
    horizon = int(spec.train_params.max_steps_in_episode)
    acfg, ppo_cfg = airl_config(cfg, env, evil_steps, horizon)
    print(
        f"online@{target} seed {seed}: {acfg.iterations} iterations, budget "
        f"{env_steps_budget(acfg, ppo_cfg, horizon)} env steps (EvIL used {evil_steps})",
        file=sys.stderr,
    )
    fit = jax.jit(make_airl(acfg, ppo_cfg, spec, horizon))
    g_params, agent, m = jax.block_until_ready(fit(key, demos, spec.train_params))  # the clock waits for the fit
    wall = time.time() - start
    # Saved as recovered (scale 1): `reward_scale` is the generator's own PPO setting, and the judge rescales every
    # method's reward by one rule (`transfer.<env>.reward_rule`).
    g = g_network(acfg, spec)
    save_reward(seed_dir / "reward", g, g_params, env=env, method="airl", seed=seed)
    save_params(seed_dir / "agent.msgpack", agent)
    judged = judge_reward(cfg, spec, spec.train_params, "train", g, g_params, judge_key(seed, "train"))
    env_steps = int(np.asarray(m["env_steps"])[-1])
    n = acfg.iterations
    curves = _steps(
        seed,
        n,
        env_steps=np.asarray(m["env_steps"]),
        cross_entropy=np.full(n, np.nan),
        true_return=np.asarray(m["policy_return"]),
        disc_loss=np.asarray(m["disc_loss"]),
    )
    extra = {"iterations": acfg.iterations, "evil_env_steps": evil_steps}
    write_reward_maps(spec, g, g_params, root / RESULTS / "online" / target / f"reward_maps_seed{seed}.npz", demos)
    return _done(target, seed, _result(env, "airl", seed, judged, env_steps, wall, extra, curves))


# --------------------------------------------------------------------------------------------------- table


@dataclass(frozen=True)
class Method:
    seed: Callable[..., SeedResult]  # (env, cfg, seed, root=staging folder) -> one seed of the online stage
    judge_saved: Callable[..., dict]  # (cfg, spec, env_params, dynamics, seed_dir, key) -> judgement


METHODS = {
    "evil": Method(evil_seed, judge_saved_reward),
    "bc": Method(bc_seed, judge_policy),
    "airl": Method(airl_seed, judge_saved_reward),
}
