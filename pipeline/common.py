"""What every pipeline stage shares: argument parsing, config loading, paths, summary rows, progress."""

from __future__ import annotations

import argparse
import multiprocessing
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from evil.checkpoint import CHECKPOINTS
from evil.config import Config
from evil.contract import summary_doc, summary_row
from evil.fitness_health import FitnessHealthError
from evil.io import FileFormatError, save_json
from evil.params import ConfigError, load_config

DATA = Path("data")
RESULTS = Path("results")


def parse_args(stage: str, targets: Iterable[str], argv: list[str] | None = None):
    """`python -m pipeline.<stage> <target> [key=value ...] [--params FILE]` -> (target, Config)."""
    targets = list(targets)
    parser = argparse.ArgumentParser(prog=f"python -m pipeline.{stage}", description=__doc__)
    parser.add_argument("target", choices=targets, help="what to run")
    parser.add_argument("overrides", nargs="*", help="config overrides in dotlist form, e.g. seeds=[0,1]")
    parser.add_argument("--params", default="params.yaml", help="the params file (default: params.yaml)")
    args = parser.parse_args(argv)
    try:
        cfg = load_config(args.params, args.overrides)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from exc
    return args.target, cfg


def run_main(fn, stage: str, targets: Iterable[str], argv: list[str] | None = None) -> None:
    """Parse, run `fn(target, cfg)`, and turn a bad input file into one clear line and exit code 2; an ES whose
    fitness carries no signal (`FitnessHealthError`, found at run time) into one line and exit code 1."""
    target, cfg = parse_args(stage, targets, argv)
    exit_on_bad_input(fn, target, cfg)


def exit_on_bad_input(fn, *args) -> None:
    """`fn(*args)`, a bad input file or config turned into one line and exit code 2, an ES whose fitness carries no
    signal into one line and exit code 1 (every stage's command line ends here)."""
    try:
        fn(*args)
    except FitnessHealthError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from exc
    except (FileFormatError, ConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from exc


def judged_row(stage: str, env: str, method: str, seed: int, dynamics: str, judged: dict, env_steps, wall_s) -> dict:
    """A summary row from a judgement (`return`, `normalized_return`, `cross_entropy`) of one method and seed."""
    return summary_row(
        stage=stage,
        env=env,
        method=method,
        variant="",
        seed=seed,
        dynamics=dynamics,
        normalized_return=judged["normalized_return"],
        cross_entropy=judged["cross_entropy"],
        env_steps=env_steps,
        wall_s=wall_s,
        **{"return": judged["return"]},
    )


def write_stage_summary(path: Path, rows: list[dict], recovery: list[dict] | None = None) -> None:
    """Each stage writes its own rows; the `report` stage merges them into results/summary.json."""
    save_json(path, summary_doc(rows, recovery))


class Progress:
    """A one-line progress bar on stderr: step / total, elapsed, ETA and a free-form status."""

    def __init__(self, total: int, label: str):
        self.total, self.label, self.start = max(int(total), 1), label, time.time()

    def update(self, done: int, status: str = "") -> None:
        elapsed = time.time() - self.start
        eta = elapsed / max(done, 1) * (self.total - done)
        width = 24
        filled = int(width * done / self.total)
        bar = "#" * filled + "-" * (width - filled)
        print(
            f"\r{self.label} [{bar}] {done}/{self.total} {elapsed:5.0f}s eta {eta:5.0f}s {status}",
            end="" if done < self.total else "\n",
            file=sys.stderr,
            flush=True,
        )


def workers(tasks: int) -> int:
    """Processes for `tasks` independent seeds: `EVIL_WORKERS` if set, else every task at once, up to two per core.

    Each XLA CPU process computes on one core (single-threaded Eigen, see evil/_xla.py). A stage's seeds take
    about equally long, so running them a core's worth at a time leaves cores idle in the last round (3 seeds on 2
    cores: the third alone, one core idle for a third of the stage); started together they share the cores and
    none idles. The cap of two per core bounds memory (each process holds its own JAX runtime, about 1 GB)."""
    raw = os.environ.get("EVIL_WORKERS", "")
    try:
        n = int(raw) if raw else 2 * (os.cpu_count() or 1)
    except ValueError as exc:
        raise SystemExit(f"error: EVIL_WORKERS={raw!r} is not a whole number") from exc
    return max(1, min(n, tasks))


def map_seeds(fn: Callable, seeds: Iterable[int]) -> list:
    """`[fn(seed) for seed in seeds]`, the seeds spread over `workers()` fresh processes; results in seed order.

    Every seed's run depends only on its own key, so the numbers are those of the serial loop. Any independent
    tasks work the same way (the experts stage maps its three dynamics). `fn` must be picklable (a module-level
    function or a `functools.partial` of one)."""
    seeds = list(seeds)
    n = workers(len(seeds))
    if n == 1:
        return [fn(seed) for seed in seeds]
    # spawn, not fork: a forked JAX runtime (threads, compiled state) is not safe to reuse.
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(n, mp_context=ctx, initializer=_die_with_parent, initargs=(os.getpid(),))
    try:
        results = list(pool.map(fn, seeds))
    except BaseException:
        # Interrupted (SIGINT) or a seed failed: stop the others now rather than wait for them (the executor's
        # default), so no worker goes on working, or writing, after the stage has given up.
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.kill()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return results


def _die_with_parent(parent: int) -> None:
    """Worker initialiser: a stage killed outright (SIGKILL, OOM) takes its workers with it, so no orphan goes
    on writing checkpoints and outputs beside the rerun that resumes from them (Linux; elsewhere a no-op)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before the request took hold
        os._exit(1)


class Staging:
    """A stage's outputs, written under `checkpoints/staging/<name>/` until every one exists, then moved into
    place as one unit (`commit`). An interrupted stage leaves its old outputs as they were.

    Paths are the final ones (relative, e.g. `data/...`, `results/...`) under `root`. `commit` first removes the
    final `metrics.json` files (the markers the next stages read), moves every other file, then the markers: a
    commit cut short leaves no metrics beside new files, which the next stage refuses, and a rerun commits again."""

    MARKERS = ("metrics.json",)

    def __init__(self, name: str):
        self.root = CHECKPOINTS / "staging" / name
        shutil.rmtree(self.root, ignore_errors=True)  # an interrupted run's leftovers: never committed

    def commit(self) -> None:
        files = sorted(p for p in self.root.rglob("*") if p.is_file())
        moves = [(src, src.relative_to(self.root)) for src in files]
        moves.sort(key=lambda m: m[1].name in self.MARKERS)  # markers last (stable: otherwise sorted)
        for _, dst in moves:
            if dst.name in self.MARKERS:
                dst.unlink(missing_ok=True)
        for src, dst in moves:
            dst.parent.mkdir(parents=True, exist_ok=True)
            _move(src, dst)
        shutil.rmtree(self.root, ignore_errors=True)


def _move(src: Path, dst: Path) -> None:
    """Rename `src` to `dst`; across file systems, copy next to `dst` first, so `dst` is never partial."""
    try:
        os.replace(src, dst)
    except OSError:
        tmp = dst.with_name(f".{dst.name}.staged.tmp")
        shutil.copy2(src, tmp)
        os.replace(tmp, dst)
        src.unlink()


def config_seed(cfg: Config) -> int:
    return int(cfg.seeds[0])
