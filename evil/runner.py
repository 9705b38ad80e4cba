"""The host runner of EvIL: generations in compiled chunks, ES restarts and start selection, checkpoints and
resume, a progress callback. The algorithm itself (one generation, one chunk) is `evil.es`; the chunked,
checkpointed loop is `evil.checkpoint.run_chunked`, the same one expert training uses.

A run's host state is `{"evil": EvilState, "rows": metrics}`: every metric has a row per generation, allocated
for the whole run and filled chunk by chunk, so the state has one shape from start to end and the checkpoint is
that state in one file (with its settings: config, key, generations, checked on resume).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from evil.checkpoint import key_list, remove_checkpoint, run_chunked, save_checkpoint
from evil.config import EvilConfig
from evil.demos import Demonstrations
from evil.envs import EnvSpec
from evil.es import Evil, EvilState, make_evil
from evil.fitness_health import FitnessHealthError, check_rows, check_scores

__all__ = ["FitnessHealthError", "remove_checkpoint", "selection_scores", "start_plan", "train_evil"]


def start_plan(cfg: EvilConfig, key: jax.Array, start: int) -> tuple[jax.Array, bool]:
    """(run key, reward negated?) of ES start `start`. Start 0 is the run itself, so one start is Algorithm 1
    unchanged; other starts fold their index into the key, except that with `restarts.mirror` an odd start keeps
    its even partner's key and begins from that partner's initial reward negated."""
    mirror = cfg.restarts.mirror
    index = start // 2 if mirror else start  # the key's index: a mirrored pair shares one
    return (key if index == 0 else jax.random.fold_in(key, index)), mirror and start % 2 == 1


def selection_scores(start_fitness: np.ndarray, window: int) -> np.ndarray:
    """Score per start: mean ES-mean fitness over the last `window` generations it ran before selection.

    `start_fitness` is `(generations, starts)` with NaN after selection (the `start_fitness` metric). A start
    whose fitness went non-finite in the window scores +inf: it is never kept over one that stayed finite."""
    ran = start_fitness[~np.isnan(start_fitness).all(axis=1)]
    if not len(ran):  # every start's fitness NaN throughout: none scores (`check_scores` refuses to pick)
        return np.full(start_fitness.shape[1], np.inf)
    scores = ran[-window:].mean(axis=0)
    return np.where(np.isfinite(scores), scores, np.inf)


def _selection_fitness(history: dict) -> np.ndarray:
    # The ES mean's own fitness when diagnostics ran, else the population's mean.
    return history["mean_fitness"] if "mean_fitness" in history else history["fitness_mean"]


def _empty_rows(evil: Evil, generations: int, starts: int = 1) -> dict[str, np.ndarray]:
    """Zeroed metric rows for `generations` generations; with several starts, also the restart record."""
    rows = {k: np.zeros((generations, *s.shape), s.dtype) for k, s in evil.row_shapes.items()}
    if starts > 1:
        rows.update(start=np.zeros(generations, np.int32), start_fitness=np.zeros((generations, starts), np.float32))
    return rows


def _run(evil: Evil, key, generations: int, checkpoint, meta: dict, on_chunk, negate=False, init=None, where=""):
    """One ES run of `key` to `generations`, chunked and checkpointed -> (final EvilState, metric rows).

    Without `init` it is one start, fresh from `key` (its reward negated if `negate`); with it, the run of all
    starts from `init()` (the selected start, whose rows carry the restart record): it goes on with the kept
    start's key, and its later rows name the kept start and have no per-start fitness."""
    chunk_rows: dict = {}

    def fresh():
        state = evil.init(jax.random.split(key)[0])
        state = evil.negate_reward(state) if negate else state
        return {"evil": state, "rows": _empty_rows(evil, generations, 1 if init is None else evil.cfg.restarts.count)}

    def step(run, end):
        state, rows = evil.restore(run["evil"]), {k: np.array(v) for k, v in run["rows"].items()}
        begin = int(state.generation)
        run_key = key if "start" not in rows else start_plan(evil.cfg, key, int(rows["start"][0]))[0]
        state, new = evil.run_chunk(state, jax.random.split(run_key)[1], int(evil.cfg.chunk), stop=end)
        for name, value in jax.device_get(new).items():
            rows[name][begin:end] = np.asarray(value)[: end - begin]
        if "start" in rows:
            rows["start"][begin:end] = rows["start"][0]
            rows["start_fitness"][begin:end] = np.nan
        # Raised before `run_chunked` writes this chunk's checkpoint: the last good one stays.
        check_rows(rows, begin, end, evil.cfg.population, where)
        chunk_rows.update({k: v[begin:end] for k, v in rows.items()})
        return {"evil": state, "rows": rows}

    report = None if on_chunk is None else lambda run, done: on_chunk(done, dict(chunk_rows), run["evil"])
    done_of = lambda run: int(run["evil"].generation)
    template = None if init is None else fresh()
    run = run_chunked(
        step,
        init or fresh,
        generations,
        evil.cfg.chunk,
        checkpoint,
        meta,
        template=template,
        done_of=done_of,
        on_chunk=report,
    )
    return evil.restore(run["evil"]), run["rows"]


def train_evil(
    cfg: EvilConfig,
    spec: EnvSpec,
    demos: Demonstrations,
    key: jax.Array,
    generations: int,
    on_chunk: Callable[[int, dict, EvilState], None] | None = None,
    checkpoint: str | Path | None = None,
    *,
    evil: Evil | None = None,
    env_params=None,
) -> tuple[EvilState, dict[str, np.ndarray]]:
    """Run `generations` generations in chunks of `cfg.chunk`; returns (final state, metrics as numpy arrays).

    After every chunk the checkpoint (if given) is written, then `on_chunk(generation, chunk_rows, state)` is
    called. If `checkpoint` holds a run of the same config, key and length, the run resumes from it — with the
    same seed this gives bit-identical metrics to an uninterrupted run (other settings raise; a damaged file is
    discarded with a message and the run starts afresh: `evil.checkpoint.load_checkpoint`). The checkpoint stays
    when the run ends (a rerun returns at once); `remove_checkpoint` it once the results are written.
    `metrics["env_steps"]` is an exact int64 count. `evil` reuses an already built (and compiled)
    `make_evil(cfg, ...)`.

    With `cfg.restarts.count` = R > 1, R starts (`start_plan`: independent, or mirrored pairs) each run
    `min(restarts.select_at, generations)` generations (checkpoints `<checkpoint>.start<r>`); the start with the
    lowest `selection_scores` goes on to `generations`. Its rows then count every start's PPO updates (up to
    selection: the sum over starts at that generation), and carry `start` (the kept start) and `start_fitness`
    (generations × R: each start's ES-mean fitness up to selection, NaN after). `on_chunk` sees each start's
    chunks too; its generation restarts from 0 with every start.

    Fitness health (`evil.fitness_health`): a member with a non-finite fitness ranks last and is counted in
    `nonfinite_members`; a generation whose every member is non-finite, `FLAT_GENERATIONS` generations running with
    one fitness for all members, or start selection with no finite score raise `FitnessHealthError` (a
    ConfigError naming the likely keys), the checkpoint left at the last good chunk.
    """
    if evil is not None and evil.cfg != cfg:
        raise ValueError("train_evil: `evil` was built from another config than `cfg`")
    evil = evil or make_evil(cfg, spec, demos, env_params)
    meta = {"config": dataclasses.asdict(cfg), "key": key_list(key), "generations": int(generations)}
    init = None
    if cfg.restarts.count > 1:
        init = lambda: _select_start(evil, key, meta, generations, checkpoint, on_chunk)
    state, history = _run(evil, key, generations, checkpoint, meta, on_chunk, init=init)
    if "inner_updates" in history:
        history["env_steps"] = history["inner_updates"].astype(np.int64) * evil.ppo.steps_per_update
    return state, history


def _select_start(evil: Evil, key, meta, generations, checkpoint, on_chunk) -> dict:
    """Run every start to the selection generation, keep the best; the kept run's state and rows (with every
    start's PPO updates counted) become the run's checkpoint, and the starts' own checkpoints are removed."""
    r = evil.cfg.restarts
    until = min(r.select_at, generations)
    runs = []
    for i in range(r.count):
        sub = None if checkpoint is None else Path(f"{checkpoint}.start{i}")
        run_key, negate = start_plan(evil.cfg, key, i)
        sub_meta = {**meta, "key": key_list(run_key), "negated": negate, "generations": until}
        runs.append(_run(evil, run_key, until, sub, sub_meta, on_chunk, negate=negate, where=f"ES start {i}"))
    fitness = np.stack([_selection_fitness(h) for _, h in runs], axis=1).astype(np.float32)
    scores = selection_scores(fitness, r.window)
    check_scores(scores)  # argmin over all-inf scores would keep start 0 on nothing
    kept = int(np.argmin(scores))
    state, history = runs[kept]
    updates = sum(h["inner_updates"].astype(np.int64) for _, h in runs)
    rows = _empty_rows(evil, generations, r.count)
    history = {
        **history,
        "inner_updates": updates.astype(history["inner_updates"].dtype),
        "env_steps": (updates * evil.ppo.steps_per_update).astype(np.float32),
        "start": np.full(until, kept, np.int32),
        "start_fitness": fitness,
    }
    for name, value in history.items():
        rows[name][:until] = value
    state = state.replace(inner_updates=jnp.asarray(sum(int(s.inner_updates) for s, _ in runs), jnp.int32))
    run = {"evil": state, "rows": rows}
    if checkpoint is not None:
        save_checkpoint(checkpoint, run, meta)
        for i in range(r.count):
            remove_checkpoint(f"{checkpoint}.start{i}")
    return run
