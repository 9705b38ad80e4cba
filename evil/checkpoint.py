"""Chunked host loops with checkpoints: a long compiled computation split into chunks, saved after each.

A checkpoint file is keyed by a fingerprint of everything that determines the run (config, seed, ...), so a
rerun with other settings never resumes from a stale one. Writes are atomic (evil.io), so a run killed at any
moment leaves either the previous or the new checkpoint, never a torn file.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax

from evil.io import FileFormatError, load_params, save_params

CHECKPOINTS = Path("checkpoints")


@functools.cache
def code_digest() -> str:
    """Digest of the library's own source: a checkpoint written by other code is never resumed.
    Read once per process: the source does not change under a running stage."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).resolve().parent.rglob("*.py")):
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def file_digest(*paths: str | Path) -> str:
    """Digest of input files (e.g. the demonstrations a run learns from)."""
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).read_bytes())
    return h.hexdigest()[:16]


def fingerprint(*parts: Any) -> str:
    """Everything that determines a run — settings, seed, input digests — plus the library's code digest."""
    text = json.dumps([code_digest(), *parts], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def checkpoint_file(name: str, fp: str, root: Path = CHECKPOINTS) -> Path:
    return root / f"{name}-{fp}.msgpack"


def run_chunked(
    step: Callable[[Any, int], Any],
    init: Callable[[], Any],
    total: int,
    chunk: int,
    path: Path | None = None,
    done_of: Callable[[Any], int] = lambda state: int(state["done"]),
    on_chunk: Callable[[Any, int], None] | None = None,
    on_resume: Callable[[int], None] | None = None,
) -> Any:
    """Advance `state = step(state, end)` in chunks until `done_of(state) == total`, checkpointing each chunk.

    `init()` builds the starting state (also the template for restoring a checkpoint); `step(state, end)` must
    bring the state to `end` done units. On success the checkpoint is removed.
    """
    state = init()
    if path is not None and path.exists():
        try:
            # Checkpoints may hold NaN by design (metrics of updates not run yet, an ES best fitness of inf).
            state = load_params(path, state, allow_nonfinite=True)
        except FileFormatError:
            path.unlink()  # a damaged checkpoint is worth nothing; start over
    done = done_of(state)
    if done and on_resume is not None:
        on_resume(done)
    while done < total:
        end = min(done + chunk, total)
        state = jax.block_until_ready(step(state, end))
        done = done_of(state)
        if path is not None:
            save_params(path, state)
        if on_chunk is not None:
            on_chunk(state, done)
    if path is not None:
        path.unlink(missing_ok=True)
    return state
