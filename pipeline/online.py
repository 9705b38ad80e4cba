"""Stage `online@<env>-<method>`: recover a reward (EvIL, AIRL) or a policy (BC) from the train-dynamics demos.

For every seed in `seeds`, writes
  data/online/<env>-<method>/seed<s>/reward.{msgpack,json}   the recovered reward (EvIL, AIRL)
  data/online/<env>-<method>/seed<s>/agent.msgpack           the policy (BC; AIRL's generator)
and results/online/<env>-<method>/{curves.csv, metrics.json, summary_rows.json, reward_maps.npz (gridworld)}.
A recovered reward is judged the way the transfer test judges it: fresh PPO agents (`transfer.<env>`) trained
on it from scratch, their true return over `evaluation.episodes` fresh episodes and their cross-entropy on the
held-out expert rollouts of the same dynamics (`pipeline.judge`). The methods are `pipeline.methods.METHODS`.

Everything the stage reads is read and checked before any training (`check_inputs`); its files are written to a
staging folder and moved into place once every seed has been trained and judged (`pipeline.common.Staging`).
An interrupted stage resumes instead of starting over: each finished seed (its result and files) is kept
(`pipeline.resumable`), and EvIL's seeds also resume mid-training from their checkpoints; both are removed only
once the outputs are in place.
"""

from __future__ import annotations

import dataclasses
import functools
import sys
from pathlib import Path

import numpy as np

from evil.checkpoint import ForeignCheckpoint, remove_checkpoint
from evil.config import Config
from evil.contract import ONLINE_ENVS
from evil.envs import make_env_from_config
from evil.io import FileFormatError, load_json, save_csv, save_json
from pipeline.common import DATA, RESULTS, Staging, run_main, write_stage_summary
from pipeline.judge import demos_of, expert_reference
from pipeline.methods import METHODS, SeedResult, evil_checkpoint
from pipeline.resumable import TaskStore, map_resumable

TARGETS = tuple(f"{e}-{m}" for e in ONLINE_ENVS for m in METHODS)


def check_judge_inputs(spec, dynamics) -> None:
    """What the judges of `dynamics` will read, checked as they check it (`spec`: the env): the train demos (the
    reward rule), each dynamics' held-out rollouts and expert reference. Raises FileFormatError naming the file."""
    demos_of(spec, "train", "demos")
    path = RESULTS / "experts" / spec.name / "metrics.json"
    for dyn in dynamics:
        demos_of(spec, dyn, "heldout")
        try:
            ref = expert_reference(spec.name, dyn)
        except FileFormatError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: no {dyn} expert_return / random_return ({exc!r})") from exc
        if not np.all(np.isfinite(ref)):
            raise FileFormatError(f"{path}: the {dyn} expert / random returns {ref} are not finite")


def check_inputs(env: str, method: str, cfg: Config) -> None:
    """Everything `online@<env>-<method>` reads, before any training: a bad file stops the stage before it has
    spent its time or touched an output."""
    check_judge_inputs(make_env_from_config(cfg.envs, env), ["train"])
    if method == "airl":  # its budget: EvIL's env steps per seed
        load_json(RESULTS / "online" / f"{env}-evil" / "metrics.json")


def write_online_results(target: str, seeds, results: list[SeedResult], root: Path = Path()) -> None:
    """Merge per-seed results into results/online/<target>/{curves.csv, metrics.json, summary_rows.json}."""
    out_res = root / RESULTS / "online" / target
    curves = [r.curves for r in results]
    save_csv(out_res / "curves.csv", {k: np.concatenate([c[k] for c in curves]) for k in curves[0]})
    save_json(out_res / "metrics.json", {f"seed{s}": r.metrics for s, r in zip(seeds, results, strict=True)})
    write_stage_summary(out_res / "summary_rows.json", [r.row for r in results])


def run_seed(method: str, env: str, cfg: Config, root: Path, seed: int) -> SeedResult:
    """One seed; a checkpoint at the seed's fingerprinted name but of another run (copied there, say) is
    discarded with a message naming it, and the seed starts afresh."""
    for _ in range(8):  # one file per try: the run's own and its restarts' (`<checkpoint>.start<r>`)
        try:
            return METHODS[method].seed(env, cfg, seed, root=root)
        except ForeignCheckpoint as exc:
            if not exc.path.exists():
                raise
            print(f"{exc}\ndiscarding the foreign checkpoint {exc.path} and starting afresh", file=sys.stderr)
            exc.path.unlink()
    raise RuntimeError(f"online@{env}-{method} seed {seed}: foreign checkpoints keep appearing")


def kept_seed(method: str, env: str, cfg: Config, root: Path, seed: int) -> dict:
    """`run_seed` as a resumable task: its files under `root`, its result as a plain mapping."""
    return dataclasses.asdict(run_seed(method, env, cfg, root, seed))


def run(target: str, cfg: Config) -> None:
    env, method = target.split("-")
    check_inputs(env, method, cfg)
    staging = Staging(f"online/{target}")
    # What a seed reads: the expert's demos and references; AIRL, EvIL's env steps (its budget).
    inputs = [DATA / "experts" / env, RESULTS / "experts" / env, RESULTS / "online" / f"{env}-evil" / "metrics.json"]
    store = TaskStore.open("online", target, cfg, inputs=inputs)
    kept = map_resumable(functools.partial(kept_seed, method, env, cfg), cfg.seeds, store, with_files=True)
    store.copy_files(cfg.seeds, staging.root)
    results = [SeedResult(**r) for r in kept]
    write_online_results(target, cfg.seeds, results, staging.root)
    staging.commit()
    store.clear()
    if method == "evil":  # only now: until the outputs are in place, a rerun resumes from them
        for seed in cfg.seeds:
            remove_checkpoint(evil_checkpoint(env, cfg, seed))


def main(argv=None):
    run_main(run, "online", TARGETS, argv)


if __name__ == "__main__":
    main()
