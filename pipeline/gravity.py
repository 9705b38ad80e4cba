"""Stage `gravity@cartpole`: recover CartPole's gravity (the simulator is known except it) from demonstrations.

Reads `data/experts/cartpole/gravity_demos.{npz,json}` (experts@cartpole's set rolled out at
`recovery.cartpole.gravity`; demos of another gravity are refused, naming the file) and the `recovery.cartpole`
and `seeds` params. For every seed EvIL runs on the genome {gravity leaf (+ reward when `learn_reward`)}
(`evil.recovery_gravity`) on gymnax's CartPole-v1 (the known simulator; `envs.cartpole` is not read: the genome
sets gravity); the seeds and the fitness probe below run in parallel, each kept as it finishes so a killed stage
resumes (`pipeline.resumable`). Writes
results/gravity/cartpole/{recovered.json, trajectory.csv, summary_rows.json, metrics.json} (the format agreed
for the recovery stages). `metrics.json` also holds `fitness_vs_gravity`: at one fixed key, the members'
cross-entropy and the transition error over a gravity grid (is gravity identifiable from the demos?).
"""

from __future__ import annotations

import functools
import sys
import time
from pathlib import Path

import jax
import numpy as np

from evil.config import Config
from evil.demos import load_demos
from evil.envs import make_env
from evil.io import FileFormatError, save_csv, save_json
from evil.params import ConfigError
from pipeline.common import DATA, RESULTS, Progress, Staging, run_main, write_stage_summary
from pipeline.resumable import TaskStore, map_resumable

TARGETS = ("cartpole",)
STAGE, EXPERIMENT, PARAM = "gravity", "cartpole", "gravity"
DEMOS = DATA / "experts" / "cartpole" / "gravity_demos"
OUT = RESULTS / "gravity" / "cartpole"

_BUILT: dict = {}  # per process: config -> (spec, demos, compiled EvIL), reused by the process's next seed


def check_config(rcfg) -> None:
    """The rules between `recovery.cartpole`'s values (before any work)."""
    for name in ("gravity", "init_gravity"):
        value = getattr(rcfg, name)
        if not rcfg.gravity_low < value < rcfg.gravity_high:
            raise ConfigError(
                f"params: key 'recovery.cartpole.{name}': expected a value inside (gravity_low, gravity_high) = "
                f"({rcfg.gravity_low}, {rcfg.gravity_high}), got {value}"
            )


def load_gravity_demos(spec, truth: float, path: Path = DEMOS):
    """The demos, checked by `load_demos` (env, arrays, kind) and for their gravity: it must be `truth`."""
    demos = load_demos(path, spec=spec, kind="demos")
    meta_path = Path(path).with_suffix(".json")
    found = demos.meta.get("env_params", {}).get("gravity")
    if not isinstance(found, int | float) or not np.isclose(found, truth, rtol=1e-6, atol=0.0):
        raise FileFormatError(
            f"{meta_path}: demonstrations are at gravity {found!r}, recovery.cartpole.gravity is {truth}: "
            "regenerate them with `dvc repro experts@cartpole`"
        )
    return demos


def _built(cfg: Config):
    from evil.recovery_gravity import make_gravity_evil

    rcfg = cfg.recovery.cartpole
    key = repr(rcfg)
    if key not in _BUILT:
        spec = make_env("cartpole")
        demos = load_gravity_demos(spec, rcfg.gravity)
        _BUILT[key] = (spec, demos, make_gravity_evil(rcfg, spec, demos))
    return _BUILT[key]


def run_seed(cfg: Config, seed: int) -> dict:
    """One seed: the ES mean's gravity after every generation, its fitness, the env steps and the wall time."""
    from evil.recovery_gravity import recover_gravity

    rcfg = cfg.recovery.cartpole
    spec, demos, evil = _built(cfg)
    bar = Progress(rcfg.evil.generations, f"gravity@cartpole seed {seed}")
    start = time.time()
    on_gen = lambda done, g, rows: bar.update(done, f"gravity {g:.3f}")
    gravity, hist, _ = recover_gravity(rcfg, spec, demos, jax.random.PRNGKey(seed), evil=evil, on_generation=on_gen)
    wall = time.time() - start
    return {
        "seed": int(seed),
        "gravity": gravity,
        "mean_fitness": np.asarray(hist["mean_fitness"], np.float32),
        "env_steps": int(hist["env_steps"][-1]),
        "wall_s": wall,
    }


def fitness_vs_gravity(cfg: Config, seed: int) -> dict:
    """At one fixed key (`seed`), every member trained from the same π₀ and key: each gravity of a grid over the
    range (the truth and the start among them) -> total fitness, its transition-error part and its cross-entropy."""
    import jax.numpy as jnp

    from evil.recovery import from_bounded
    from evil.recovery_gravity import population_fitness, transition_error, transition_scale

    rcfg = cfg.recovery.cartpole
    spec, demos, evil = _built(cfg)
    low, high = rcfg.gravity_low, rcfg.gravity_high
    grid = np.unique(np.r_[np.linspace(low, high, 8)[1:-1], rcfg.gravity, rcfg.init_gravity]).astype(np.float32)
    total = population_fitness(evil, grid, low, high, jax.random.PRNGKey(seed), rcfg.evil.inner.max)
    error = jax.jit(jax.vmap(transition_error(spec.env, evil.genome_to_env_params, transition_scale(demos)), (0, None)))
    genomes = {"env": {PARAM: from_bounded(jnp.asarray(grid), low, high).astype(jnp.float32)}}
    data = {k: jnp.asarray(getattr(demos, k)) for k in ("obs", "actions", "next_obs", "mask")}
    err = np.asarray(error(genomes, {**data, "env_params": spec.train_params}))
    ce = total - rcfg.model_weight * err
    pairs = ", ".join(f"{g:.2f}: CE {c:.4f}" for g, c in zip(grid, ce, strict=True))
    print(f"fitness vs gravity (fixed key): {pairs}", file=sys.stderr)
    return {
        "key_seed": int(seed),
        "num_inner": int(rcfg.evil.inner.max),
        "gravity": grid.tolist(),
        "fitness": total.tolist(),
        "cross_entropy": ce.tolist(),
        "transition_error": err.tolist(),
    }


def gravity_task(cfg: Config, task: int | str) -> dict:
    """One of the stage's tasks: a seed's recovery, or (`"probe"`) the fitness over gravity at the first seed's key."""
    return fitness_vs_gravity(cfg, int(cfg.seeds[0])) if task == "probe" else run_seed(cfg, task)


def _mean_se(x) -> tuple[float, float]:
    x = np.asarray(x, float)
    return float(x.mean()), float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0


def write_outputs(cfg: Config, results: list[dict], probe: dict, root: Path, wall: float) -> dict:
    rcfg = cfg.recovery.cartpole
    truth, init, low, high = rcfg.gravity, rcfg.init_gravity, rcfg.gravity_low, rcfg.gravity_high
    out = root / OUT
    seeds, recovery = [], []
    for r in results:
        est = float(r["gravity"][-1])
        abs_err, rel_err = abs(est - truth), abs(est - truth) / truth
        entry = dict(truth=truth, estimate=est, init=init, abs_error=abs_err, rel_error=rel_err, low=low, high=high)
        seeds.append({"seed": r["seed"], "params": {PARAM: entry}})
        recovery.append(
            dict(stage=STAGE, experiment=EXPERIMENT, seed=r["seed"], param=PARAM, truth=truth, estimate=est)
            | dict(abs_error=abs_err, rel_error=rel_err)
        )
    mean, se = _mean_se([s["params"][PARAM]["estimate"] for s in seeds])
    summary = {PARAM: {"estimate": mean, "se": se, "truth": truth, "abs_error": abs(mean - truth)}}
    options = {"learn_reward": rcfg.learn_reward, "model_weight": rcfg.model_weight}
    doc = {"stage": STAGE, "experiment": EXPERIMENT, "params": [PARAM], "seeds": seeds, "mean": summary, **options}
    save_json(out / "recovered.json", doc)
    g = len(results[0]["gravity"])
    save_csv(
        out / "trajectory.csv",
        {
            "seed": np.concatenate([np.full(g, r["seed"]) for r in results]),
            "generation": np.tile(np.arange(1, g + 1), len(results)),  # the ES mean after this generation
            PARAM: np.concatenate([r["gravity"] for r in results]),
            # the fitness of the mean this generation started from (the ES mean's diagnostic agent)
            "mean_fitness": np.concatenate([r["mean_fitness"] for r in results]),
        },
    )
    write_stage_summary(out / "summary_rows.json", [], recovery)
    metrics = {
        "truth": truth,
        "init": init,
        "range": [low, high],
        **options,
        "mean_estimate": mean,
        "se_estimate": se,
        "mean_rel_error": abs(mean - truth) / truth,
        "per_seed": {f"seed{r['seed']}": {"estimate": float(r["gravity"][-1]), "wall_s": r["wall_s"]} for r in results},
        "env_steps": {f"seed{r['seed']}": r["env_steps"] for r in results},
        "fitness_vs_gravity": probe,
        "wall_s": wall,
    }
    save_json(out / "metrics.json", metrics)
    return metrics


def run(target: str, cfg: Config) -> None:
    rcfg = cfg.recovery.cartpole
    check_config(rcfg)
    load_gravity_demos(make_env("cartpole"), rcfg.gravity)  # before any training
    start = time.time()
    staging = Staging(f"{STAGE}/{target}")
    store = TaskStore.open(STAGE, target, cfg, inputs=[DEMOS.with_suffix(".npz"), DEMOS.with_suffix(".json")])
    *results, probe = map_resumable(functools.partial(gravity_task, cfg), [*cfg.seeds, "probe"], store)
    m = write_outputs(cfg, results, probe, staging.root, time.time() - start)
    staging.commit()
    store.clear()
    print(
        f"gravity@cartpole: truth {rcfg.gravity}, estimate {m['mean_estimate']:.3f} ± {m['se_estimate']:.3f} "
        f"(n={len(results)}, rel. error {100 * m['mean_rel_error']:.1f}%), {m['wall_s']:.0f}s",
        file=sys.stderr,
    )


def main(argv=None):
    run_main(run, STAGE, TARGETS, argv)


if __name__ == "__main__":
    main()
