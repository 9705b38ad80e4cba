"""Stage `shaping@gridworld-<method>`: can an evolved potential make a recovered reward faster to learn? (issue 16
item 5; the library is `evil.shaping`)

    python -m pipeline.shaping gridworld-evil [--generations 6] [--every N] [key=value ...]

For every seed: the recovered reward (`SOURCES`: the online stage's, online@gridworld-<method>;
data/<stage>/<name>/seed<s>/reward), rescaled by the judge's one
rule (`transfer.<env>.reward_rule`), gets a potential Φ evolved by `ShapingSearch` on the TRAIN dynamics with the
judge's PPO (`transfer.<env>.ppo`): population `--population` (default `evil.<env>.population`), `--generations`
generations, each member's fitness the area under a fresh agent's learning curve of `--search-share` x
`transfer.<env>.num_updates` updates (the reported agents train all of them) scored every `--every`
updates (default: 30 points) by the recovered reward's OWN return (measure "reward"; never the true reward). Then
`transfer.<env>.seeds` fresh agents at keys shared by both runs train on r (Φ = 0) and on r' = r + γΦ(s') − Φ(s)
(the evolved mean Φ, zero at terminal states) in the train and the test dynamics; their normalised TRUE return
((R - random) / (expert - random), the experts stage's references of that dynamics, over `evaluation.episodes`
episodes) is recorded along the curve, and the env steps (per agent) at which the agents' mean curve first reaches
`THRESHOLD` (NaN: never). The true reward is only ever reported, never optimised.

Writes results/shaping/<target>/: metrics.json (per seed and dynamics steps_unshaped, steps_shaped, ratio =
shaped / unshaped (NaN when either is NaN), final_unshaped, final_shaped; per seed the search's mean_area and
fitness_std per generation), curves.csv (seed, dynamics, shaping "none" / "evolved", env_steps, normalized_return:
the mean over the judge's agents) and summary_rows.json (variants "shaped" and "unshaped", env_steps = the steps to
`THRESHOLD`). Every input is checked before any work; each seed is kept as it finishes (`pipeline.resumable`, its
fingerprint includes the two options), and the outputs are moved into place together (`Staging`).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from evil.config import Config
from evil.envs import make_env_from_config
from evil.evaluate import normalized_return
from evil.fitness_health import check_rows
from evil.io import load_reward, save_json
from evil.params import ConfigError
from evil.shaping import ShapingConfig, ShapingSearch, learning_curve, steps_to
from evil.transfer import Rescaled, judge_factor
from pipeline.common import DATA, RESULTS, Staging, judged_row, run_main, write_stage_summary
from pipeline.judge import demos_of, expert_reference, judge_ppo
from pipeline.online import check_judge_inputs
from pipeline.resumable import TaskStore, map_resumable

TARGETS = ("gridworld-evil", "gridworld-airl")
THRESHOLD = 0.9  # normalised true return: expert 1, random 0
MEASURE = "reward"  # the search's fitness: the recovered reward's own return
DYNAMICS = ("train", "test")
SHAPINGS = {"none": "unshaped", "evolved": "shaped"}  # curves.csv's name -> metrics' and rows' name
POINTS = 30  # the default curve's scoring points
JUDGED = ("return", "normalized_return", "cross_entropy")  # a summary row's judgement (the last point)
# Key offsets beyond the judges' (pipeline.judge.JUDGE_KEY_OFFSETS: 1000-3000) and the methods' (the seed itself).
SEARCH_KEY, AGENT_KEY = 4000, 5000


@dataclasses.dataclass(frozen=True)
class Run:
    """What a seed's result depends on beyond the params: the whole config and the stage's two options."""

    cfg: Config
    generations: int
    every: int
    population: int | None = None  # the search's members (default: evil.<env>.population)
    search_share: float = 1.0  # the search's curves: this share of the judge's updates (the reported: all of them)


def default_every(num_updates: int) -> int:
    return max(1, num_updates // POINTS)


def search_updates(run: Run, env: str) -> int:
    """The search's curve length: `search_share` of the judge's updates, at least one scoring interval."""
    return max(run.every, round(run.search_share * getattr(run.cfg.transfer, env).num_updates))


def shaping_config(run: Run, env: str) -> ShapingConfig:
    return ShapingConfig(
        population=run.population or getattr(run.cfg.evil, env).population,
        generations=run.generations,
        num_updates=search_updates(run, env),
        every=run.every,
        measure=MEASURE,
    )


# Where each target's recovered reward comes from: the online stage, for both methods (the same budget and the
# rewards the online and transfer stages report). Not ablate@reference: at half the online generations its reward
# trains agents to 0.55 normalised train return, and no agent, shaped or not, reached the 0.9 that the measure
# (env steps to 0.9) needs (issue 16 note).
SOURCES = {"gridworld-evil": ("online", "gridworld-evil"), "gridworld-airl": ("online", "gridworld-airl")}


def reward_stem(target: str, seed: int):
    stage, name = SOURCES[target]
    return DATA / stage / name / f"seed{seed}" / "reward"


def ratio(shaped: float, unshaped: float) -> float:
    """steps_shaped / steps_unshaped; NaN when either never reached the threshold."""
    return float(shaped / unshaped) if np.isfinite(shaped) and np.isfinite(unshaped) and unshaped > 0 else float("nan")


def search_phi(search: ShapingSearch, generations: int, key, where: str):
    """`generations` ES generations from Φ = 0 -> (mean Φ, per-generation mean_area and fitness_std); a population
    whose fitness carries no signal stops the stage (`evil.fitness_health`)."""
    k_init, k_gen = jax.random.split(key)
    state = search.init(k_init)
    fitness, areas = [], []
    for g in range(generations):
        state, row = search.generation(state, k_gen)  # the generation index is folded into the key inside
        fitness.append(np.asarray(row["fitness"], np.float64))
        areas.append(float(row["mean_area"]))
        f = np.stack(fitness)
        rows = {"nonfinite_members": (~np.isfinite(f)).sum(1), "fitness_min": f.min(1), "fitness_max": f.max(1)}
        check_rows(rows, g, g + 1, search.cfg.population, where)
        print(f"{where} generation {g}: mean's area {areas[-1]:.4f} ({MEASURE}, lower is better)", file=sys.stderr)
    return search.mean_phi(state), {"mean_area": areas, "fitness_std": [float(np.std(x)) for x in fitness]}


def agents_curve(search: ShapingSearch, num_updates: int, episodes: int, horizon: int):
    """Jitted (keys, Φ, env params, held-out demos) -> one `learning_curve` of `num_updates` per key (vmapped),
    `episodes` per score."""
    cfg = search.cfg

    def one(key, phi, env_params, demos):
        return learning_curve(
            search.shaped, search.ppo, search.spec, env_params, search.reward_params, phi, key,
            num_updates, cfg.every, demos, episodes, horizon,
        )  # fmt: skip

    return jax.jit(jax.vmap(one, in_axes=(0, None, None, None)))


def shaping_seed(target: str, run: Run, seed: int) -> dict:
    """One seed: evolve Φ for its recovered reward on the train dynamics, then judge r and r' on train and test."""
    start = time.time()
    cfg, (env, _) = run.cfg, target.split("-")
    spec, tcfg, ppo = make_env_from_config(cfg.envs, env), getattr(cfg.transfer, env), judge_ppo(cfg, env)
    reward, params, _ = load_reward(reward_stem(target, seed), spec=spec)
    factor = 1.0
    if tcfg.reward_rule == "true_mean_abs":
        factor = judge_factor(reward, params, demos_of(spec, "train", "demos"))
    scaled = (params, jnp.asarray(factor, jnp.float32))
    search = ShapingSearch(shaping_config(run, env), ppo, spec, spec.train_params, Rescaled(reward), scaled)
    where = f"shaping@{target} seed {seed}"
    phi, searched = search_phi(search, run.generations, jax.random.PRNGKey(SEARCH_KEY + seed), where)
    out = {"search": searched, "judge_reward_factor": factor, "curves": {}}
    curves_of = {}  # by horizon: one compiled program for every dynamics of the same episode length
    for i, dyn in enumerate(DYNAMICS):
        env_params, heldout = spec.params(dyn), demos_of(spec, dyn, "heldout")
        expert, random = expert_reference(env, dyn)
        horizon = int(env_params.max_steps_in_episode)
        if horizon not in curves_of:
            curves_of[horizon] = agents_curve(search, tcfg.num_updates, cfg.evaluation.episodes, horizon)
        curve = curves_of[horizon]
        # The same agents' keys for r and r': only the shaping differs.
        keys = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(AGENT_KEY + seed), i), tcfg.seeds)
        judged, curves = {}, {}
        for name, p in (("none", search.phi0), ("evolved", phi)):
            scores, steps = curve(keys, p, env_params, heldout)
            returns = -np.asarray(scores["true_return"], np.float64)  # [agents, points]
            norm = (returns - random) / (expert - random) if abs(expert - random) > 1e-8 else returns * np.nan
            steps = np.asarray(steps[0], np.int64)
            mean = norm.mean(axis=0)
            curves[name] = {"env_steps": steps, "normalized_return": mean}
            last = float(returns[:, -1].mean())
            judged[SHAPINGS[name]] = {
                "return": last,
                "normalized_return": normalized_return(last, random, expert),
                "cross_entropy": float(np.mean(scores["cross_entropy"][:, -1])),
                "steps": float(steps_to(jnp.asarray(mean), jnp.asarray(steps), THRESHOLD)),
                "steps_per_agent": [float(steps_to(jnp.asarray(n), jnp.asarray(steps), THRESHOLD)) for n in norm],
            }
        s, u = judged["shaped"]["steps"], judged["unshaped"]["steps"]
        out[dyn] = {
            "steps_unshaped": u,
            "steps_shaped": s,
            "ratio": ratio(s, u),
            "final_unshaped": judged["unshaped"]["normalized_return"],
            "final_shaped": judged["shaped"]["normalized_return"],
            "steps_per_agent_unshaped": judged["unshaped"]["steps_per_agent"],
            "steps_per_agent_shaped": judged["shaped"]["steps_per_agent"],
            "judged": {k: {m: v[m] for m in JUDGED} for k, v in judged.items()},
        }
        out["curves"][dyn] = curves
        print(f"{where} ({dyn}): steps to {THRESHOLD} unshaped {u:.0f}, shaped {s:.0f} (ratio {out[dyn]['ratio']:.3f})")
    out["wall_s"] = time.time() - start
    return out


def check_inputs(target: str, cfg: Config) -> None:
    """Everything the stage reads, before any work: every seed's reward (of this env), the train demos (the reward
    rule), the train and test held-out demos and expert references. Raises FileFormatError naming the file."""
    spec = make_env_from_config(cfg.envs, target.split("-")[0])
    for seed in cfg.seeds:
        load_reward(reward_stem(target, seed), spec=spec)
    check_judge_inputs(spec, DYNAMICS)


def write_csv(path, rows: list[tuple]) -> None:
    """curves.csv (text columns, so not `evil.io.save_csv`); written under the staging folder, moved on commit."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["seed,dynamics,shaping,env_steps,normalized_return"]
    lines += [f"{s},{d},{h},{int(n)},{'nan' if not np.isfinite(v) else repr(float(v))}" for s, d, h, n, v in rows]
    path.write_text("\n".join(lines) + "\n")


def write_results(target: str, run: Run, results: list[dict], root) -> None:
    env, method = target.split("-")
    scfg = shaping_config(run, env)
    metrics = {
        "threshold": THRESHOLD,
        "generations": run.generations,
        "population": scfg.population,
        "search_updates": scfg.num_updates,
        "num_updates": getattr(run.cfg.transfer, env).num_updates,
        "every": scfg.every,
        "measure": MEASURE,
        "judge_seeds": getattr(run.cfg.transfer, env).seeds,
        "curve_env_steps": int(results[0]["curves"]["train"]["none"]["env_steps"][-1]),  # the curve's whole budget
    }
    rows, csv = [], []
    for seed, r in zip(run.cfg.seeds, results, strict=True):
        metrics[f"seed{seed}"] = {
            **{dyn: {k: v for k, v in r[dyn].items() if k != "judged"} for dyn in DYNAMICS},
            "search": r["search"],
            "judge_reward_factor": r["judge_reward_factor"],
            "wall_s": r["wall_s"],
        }
        for dyn in DYNAMICS:
            for name, variant in SHAPINGS.items():
                c = r["curves"][dyn][name]
                csv += [(seed, dyn, name, n, v) for n, v in zip(c["env_steps"], c["normalized_return"], strict=True)]
                steps = r[dyn][f"steps_{variant}"]
                row = judged_row("shaping", env, method, seed, dyn, r[dyn]["judged"][variant], steps, r["wall_s"])
                rows.append({**row, "variant": variant})
    out = root / RESULTS / "shaping" / target
    save_json(out / "metrics.json", metrics)
    write_csv(out / "curves.csv", csv)
    write_stage_summary(out / "summary_rows.json", rows)


def run(
    target: str,
    cfg: Config,
    generations: int = 6,
    every: int | None = None,
    population: int | None = None,
    search_share: float = 1.0,
) -> None:
    env = target.split("-")[0]
    num_updates = getattr(cfg.transfer, env).num_updates
    every = default_every(num_updates) if every is None else every
    if every > num_updates:
        raise ConfigError(f"--every {every} is longer than the curve (transfer.{env}.num_updates={num_updates})")
    check_inputs(target, cfg)
    if population is not None and (population < 2 or population % 2):
        raise ConfigError(f"--population: expected an even number >= 2, got {population}")
    if not 0 < search_share <= 1:
        raise ConfigError(f"--search-share: expected a value in (0, 1], got {search_share}")
    job = Run(cfg, generations, every, population, search_share)
    inputs = [reward_stem(target, 0).parent.parent, DATA / "experts" / env, RESULTS / "experts" / env]
    store = TaskStore.open("shaping", target, job, inputs=inputs)  # fingerprinted by the config and both options
    results = map_resumable(functools.partial(shaping_seed, target, job), cfg.seeds, store)
    staging = Staging(f"shaping/{target}")
    write_results(target, job, results, staging.root)
    staging.commit()
    store.clear()


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer (>= 1), got {value}")
    return value


def main(argv=None):
    options = argparse.ArgumentParser(prog="python -m pipeline.shaping", add_help=False)
    options.add_argument("--generations", type=_positive, default=6, help="Φ's ES generations (default 6)")
    options.add_argument("--every", type=_positive, default=None, help=f"score every N updates ({POINTS} points)")
    options.add_argument("--population", type=_positive, default=None, help="Φ's ES members (evil.<env>.population)")
    options.add_argument("--search-share", type=float, default=1.0, help="search curves: share of the judge's updates")
    known, rest = options.parse_known_args(argv)
    if {"-h", "--help"} & set(rest):
        print(options.format_help().replace("usage:", "stage options:", 1))  # then the common arguments' help
    fn = functools.partial(
        run,
        generations=known.generations,
        every=known.every,
        population=known.population,
        search_share=known.search_share,
    )
    run_main(fn, "shaping", TARGETS, rest)


if __name__ == "__main__":
    main()
