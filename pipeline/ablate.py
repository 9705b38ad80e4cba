"""Stage `ablate@<setting>`: one ablation setting of EvIL on Gridworld, trained and judged (issue 16; Fig. 4).

    python -m pipeline.ablate l1-1e-3 --group regulariser --budget own --share 0.5 \\
        --base evil.gridworld.restarts.select_at=5 \\
        --set evil.gridworld.distill.enabled=false evil.gridworld.l1_lambda=1e-3

A setting is `params.yaml` as it is, under the ablations' common base (`--base` overrides and `--share`: the
setting runs `share` × `evil.gridworld.generations`, at least one, so it follows every scale profile) and its own
overrides (`--set`), in the dotlist grammar `evil.params.load_config` checks: an unknown key or a bad value fails
before any work, naming the key. dvc.yaml's `ablate` stage lists the settings (`foreach`), so a setting is one line
there and no setting is a code path: they are all `evil.es` under another `EvilConfig`. What a setting is comes
from its effective config (`evil.ablations.roles`), never from its name. `--budget equal` gives the setting the
reference's PPO updates (the base alone: `evil.ablations.planned_updates`); it then runs as many generations as fit
(at least one: `over_budget` says when even one does not).

For every seed in `seeds`: EvIL trains on the train demos (checkpointed: a killed stage resumes), then the online
stage's judge (`pipeline.judge.judge_reward`, keys `judge_key(seed, dynamics)`) trains fresh PPO agents on the
recovered reward on the train, the validation and the test dynamics. Writes
data/ablate/<setting>/seed<s>/reward.{msgpack,json} (the recovered reward) and results/ablate/<setting>/{metrics.json,
curves.csv, summary_rows.json} (rows: stage ablate, method evil, variant = the setting).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
import time
from pathlib import Path

import jax
import numpy as np

from evil.ablations import BUDGETS, GROUPS, diagnostic_updates, generations_for_budget, planned_updates, roles
from evil.checkpoint import CHECKPOINTS, ForeignCheckpoint, file_digest, fingerprint, remove_checkpoint
from evil.config import Config
from evil.envs import make_env_from_config
from evil.io import save_csv, save_json, save_reward
from evil.params import load_config
from pipeline.common import DATA, RESULTS, Progress, Staging, exit_on_bad_input, judged_row, write_stage_summary
from pipeline.judge import judge_key, judge_reward
from pipeline.methods import EVIL_DIAGNOSTICS, _evil_for  # the online stage's EvIL build (demos, held-out set)
from pipeline.online import check_judge_inputs
from pipeline.resumable import TaskStore, map_resumable

ENV = "gridworld"  # the ablation environment at cpu scale (issue 16)
DYNAMICS = ("train", "val", "test")


@dataclasses.dataclass(frozen=True)
class Setting:
    name: str
    group: str
    budget: str
    share: float
    base: tuple[str, ...]
    overrides: tuple[str, ...]


def _with_evil(cfg: Config, ecfg) -> Config:
    return dataclasses.replace(cfg, evil=dataclasses.replace(cfg.evil, **{ENV: ecfg}))


def _shared(ecfg, share: float):
    return dataclasses.replace(ecfg, generations=max(1, round(share * ecfg.generations)))


def configs(setting: Setting, params: str | Path = "params.yaml") -> tuple[Config, Config]:
    """(the setting's config, the reference's: the base alone), each checked by `load_config`; the setting's
    generations set by its budget rule. Raises ConfigError."""
    reference = load_config(params, list(setting.base))
    cfg = load_config(params, [*setting.base, *setting.overrides])
    ref_evil = _shared(getattr(reference.evil, ENV), setting.share)
    ecfg = _shared(getattr(cfg.evil, ENV), setting.share)
    if setting.budget == "equal":
        ecfg = dataclasses.replace(ecfg, generations=generations_for_budget(ecfg, planned_updates(ref_evil)))
    return _with_evil(cfg, ecfg), _with_evil(reference, ref_evil)


def budget_record(setting: Setting, cfg: Config, reference: Config) -> dict:
    """What the setting is and what it spends beside the reference (`metrics.json`'s header)."""
    ecfg, ref = getattr(cfg.evil, ENV), getattr(reference.evil, ENV)
    judge = getattr(cfg.transfer, ENV).num_updates
    planned, budget = planned_updates(ecfg), planned_updates(ref)
    return {
        "setting": setting.name,
        "group": setting.group,
        "roles": roles(ecfg, judge),
        "reference_roles": roles(ref, judge),
        "budget": setting.budget,
        "overrides": list(setting.overrides),
        "base": list(setting.base),
        "share": setting.share,
        "generations": ecfg.generations,
        "reference_generations": ref.generations,
        "planned_updates": planned,
        "diagnostic_updates": diagnostic_updates(ecfg),
        "reference_updates": budget,
        "over_budget": bool(setting.budget == "equal" and planned > budget),
        "judge_updates": judge,
    }


def checkpoint(setting: str, cfg: Config, seed: int) -> Path:
    ecfg = getattr(cfg.evil, ENV)
    demos = file_digest(DATA / "experts" / ENV / "train_demos.npz")
    fp = fingerprint(dataclasses.asdict(ecfg), dataclasses.asdict(getattr(cfg.envs, ENV)), seed, demos)
    return CHECKPOINTS / "ablate" / setting / f"seed{seed}-{fp}"


def train_and_judge(setting: str, cfg: Config, root: Path, seed: int) -> dict:
    """One seed: EvIL on the train demos (resumable), its reward saved under `root` (the task's files: data/ablate/
    <setting>/seed<s>/reward.{msgpack,json}) and judged on every dynamics."""
    from evil.runner import train_evil

    ecfg = getattr(cfg.evil, ENV)
    spec, demos, evil = _evil_for(ENV, cfg)
    bar = Progress(ecfg.generations * ecfg.restarts.count, f"ablate@{setting} seed {seed}")
    done = [0]

    def on_chunk(generation, rows, state):
        done[0] += len(rows["k"])
        bar.update(done[0], f"fitness {float(rows['mean_fitness'][-1]):.3f} k={int(rows['k'][-1])}")

    start = time.time()
    ckpt = checkpoint(setting, cfg, seed)
    for _ in range(8):  # a checkpoint of another run at this name (copied there, say) is discarded, once per file
        try:
            state, hist = train_evil(ecfg, spec, demos, jax.random.PRNGKey(seed), ecfg.generations, on_chunk, ckpt,
                                     evil=evil)  # fmt: skip
            break
        except ForeignCheckpoint as exc:
            print(f"{exc}\ndiscarding the foreign checkpoint {exc.path}", file=sys.stderr)
            exc.path.unlink(missing_ok=True)
    else:
        raise RuntimeError(f"ablate@{setting} seed {seed}: foreign checkpoints keep appearing at {ckpt}")
    wall = time.time() - start
    params = evil.mean_genome(state)["reward"]
    out = root / DATA / "ablate" / setting / f"seed{seed}" / "reward"
    save_reward(out, evil.reward, params, env=ENV, method="evil", seed=seed, setting=setting)
    judged = {
        dyn: judge_reward(cfg, spec, spec.params(dyn), dyn, evil.reward, params, judge_key(seed, dyn))
        for dyn in DYNAMICS
    }
    g = np.arange(1, len(hist["mean_fitness"]) + 1)
    curves = {
        "seed": np.full(len(g), seed),
        "step": g,
        "cross_entropy": hist["mean_fitness"],
        "heldout_cross_entropy": hist["mean_heldout_ce"],
        "true_return": hist["mean_true_return"],
        "env_steps": hist["env_steps"],
        **{k: hist[k] for k in EVIL_DIAGNOSTICS if k in hist},
        "fitness_std": np.std(np.asarray(hist["fitness"]), axis=-1),
        "inner_updates": hist["inner_updates"],
    }
    env_steps = int(hist["env_steps"][-1])
    rows = []
    for dyn in DYNAMICS:
        row = judged_row("ablate", ENV, "evil", seed, dyn, judged[dyn], env_steps, wall)
        rows.append({**row, "variant": setting})
    metrics = {
        **judged,
        "env_steps": env_steps,
        "inner_updates": int(hist["inner_updates"][-1]),
        "wall_s": wall,
        "final_mean_fitness": float(hist["mean_fitness"][-1]),
        "final_true_fitness": float(hist["true_fitness"][-1]),
        "final_null_fitness": float(hist["null_fitness"][-1]),
    }
    summary = ", ".join(f"{d} {judged[d]['normalized_return']:.3f}" for d in DYNAMICS)
    print(f"ablate@{setting} seed {seed}: normalised return {summary}; {env_steps} env steps", file=sys.stderr)
    return {"metrics": metrics, "rows": rows, "curves": curves}


def run(setting: Setting, params: str | Path = "params.yaml") -> None:
    cfg, reference = configs(setting, params)
    spec = make_env_from_config(cfg.envs, ENV)
    check_judge_inputs(spec, DYNAMICS)
    header = budget_record(setting, cfg, reference)
    print(
        f"ablate@{setting.name}: {header['roles']}, {header['generations']} generations, "
        f"{header['planned_updates']} PPO updates (reference {header['reference_updates']})",
        file=sys.stderr,
    )
    store = TaskStore.open("ablate", setting.name, cfg, inputs=[DATA / "experts" / ENV, RESULTS / "experts" / ENV])
    kept = map_resumable(functools.partial(train_and_judge, setting.name, cfg), cfg.seeds, store, with_files=True)
    staging = Staging(f"ablate/{setting.name}")
    store.copy_files(cfg.seeds, staging.root)
    out = staging.root / RESULTS / "ablate" / setting.name
    curves = [r["curves"] for r in kept]
    save_csv(out / "curves.csv", {k: np.concatenate([np.asarray(c[k]) for c in curves]) for k in curves[0]})
    seeds = {f"seed{s}": r["metrics"] for s, r in zip(cfg.seeds, kept, strict=True)}
    save_json(out / "metrics.json", {**header, **seeds})
    write_stage_summary(out / "summary_rows.json", [row for r in kept for row in r["rows"]])
    staging.commit()
    store.clear()
    for seed in cfg.seeds:
        remove_checkpoint(checkpoint(setting.name, cfg, seed))


def parse(argv=None) -> tuple[Setting, str]:
    ap = argparse.ArgumentParser(prog="python -m pipeline.ablate", description=__doc__.split("\n\n")[0])
    ap.add_argument("setting", help="the setting's name (dvc.yaml's ablate foreach key)")
    ap.add_argument("--group", required=True, choices=(*GROUPS, "reference"))
    ap.add_argument("--budget", default="own", choices=BUDGETS)
    ap.add_argument("--share", type=float, default=1.0, help="generations: share x evil.gridworld.generations")
    ap.add_argument("--base", nargs="*", default=[], help="the ablations' common overrides")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--set", nargs="*", default=[], dest="overrides", help="the setting's own overrides")
    args = ap.parse_args(argv)
    if not 0 < args.share <= 1:
        ap.error(f"--share: expected a value in (0, 1], got {args.share}")
    setting = Setting(args.setting, args.group, args.budget, args.share, tuple(args.base), tuple(args.overrides))
    return setting, args.params


def main(argv=None) -> None:
    setting, params = parse(argv)
    exit_on_bad_input(run, setting, params)


if __name__ == "__main__":
    main()
