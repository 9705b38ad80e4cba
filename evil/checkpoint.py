"""Chunked host loops with checkpoints: a long compiled computation split into chunks, saved after each.

The one mechanism for every resumable run (EvIL's runner, expert training): `run_chunked` advances a state of
fixed structure chunk by chunk and writes it after each one as a checkpoint, one flax msgpack file holding
`{"meta": <JSON text>, "digest": <of the state's bytes>, "state": <the state>}`. The resume rule
(`load_checkpoint`): a checkpoint resumes only the run it was written for (`meta`: the settings, key and length
that fix the run, checked on resume: other settings raise `ForeignCheckpoint`, naming the file and the setting;
a stage whose file names are fingerprints discards it, see pipeline/online.py); one that cannot be read
(truncated, another structure, another format, bytes changed: the digest) is worth nothing: it is deleted with a
message on stderr and the run starts afresh.

Files are keyed by a fingerprint of everything that determines the run (config, seed, input digests, the
library's code), so a rerun with other settings finds another file rather than a stale one. Writes are atomic
(evil.io), so a run killed at any moment leaves either the previous or the new checkpoint, never a torn file.
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from evil.io import FileFormatError, load_params, save_params

CHECKPOINTS = Path("checkpoints")


class ForeignCheckpoint(ValueError):
    """A readable checkpoint written for another run (other settings, key or length); `path` is the file."""

    def __init__(self, path: Path, message: str):
        super().__init__(message)
        self.path = Path(path)

    def __reduce__(self):  # picklable: it may cross from a worker process to the stage
        return type(self), (self.path, str(self))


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


def key_list(key) -> list[int]:
    """A PRNG key (raw or typed) as a JSON-able list of ints, for a checkpoint's meta."""
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.key_data(key)
    return np.asarray(key).astype(np.int64).reshape(-1).tolist()


def _as_json(meta: dict | None) -> str:
    return json.dumps(meta or {}, sort_keys=True, default=str)


def _digest(state_dict: Any) -> str:
    return hashlib.sha256(serialization.msgpack_serialize(state_dict)).hexdigest()


def save_checkpoint(path: str | Path, state: Any, meta: dict | None = None) -> Path:
    """Write `state` (a pytree of arrays) and the `meta` it was run under as one checkpoint file, atomically.
    The digest of the state's bytes lets a resume tell a damaged file (a changed byte still parses) from a good one."""
    digest = _digest(serialization.to_state_dict(state))
    return save_params(path, {"meta": _as_json(meta), "digest": digest, "state": state})


def load_checkpoint(path: str | Path, template: Any, meta: dict | None = None) -> Any | None:
    """The state saved in `path`, restored into the structure of `template`; None if there is no usable one.

    Every entry of `meta` must equal the one the checkpoint was written with, else `ForeignCheckpoint` (a
    ValueError naming the file and the entry). A file that cannot be read as a checkpoint of `template`'s
    structure and shapes, or whose bytes changed, is deleted, with a message on stderr, and None returned: the run
    starts afresh."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        try:
            raw = serialization.msgpack_restore(path.read_bytes())
            saved_json, digest = raw["meta"], raw["digest"]
            saved = json.loads(saved_json)
            if not isinstance(saved, dict):
                raise TypeError(f"its meta is a {type(saved).__name__}, not a mapping")
            if digest != _digest(raw["state"]):
                raise ValueError("its state does not match its digest (bytes changed since it was written)")
        except Exception as exc:  # msgpack raises several types for corrupt input
            raise FileFormatError(f"{path}: not a checkpoint ({type(exc).__name__}: {exc})") from exc
        for name, value in json.loads(_as_json(meta)).items():
            if saved.get(name) != value:
                raise ForeignCheckpoint(
                    path,
                    f"{path}: checkpoint was written with a different {name}; "
                    "delete it or pass the original settings to resume",
                )
        # Checkpoints may hold NaN by design (metrics of updates not run yet, an ES best fitness of inf).
        template = {"meta": saved_json, "digest": digest, "state": template}
        return load_params(path, template, allow_nonfinite=True)["state"]
    except FileFormatError as exc:
        print(f"{exc}\ndiscarding the damaged checkpoint {path} and starting afresh", file=sys.stderr)
        path.unlink(missing_ok=True)
        return None


def remove_checkpoint(path: str | Path) -> None:
    """Delete a checkpoint, e.g. once its run has finished and its results are written."""
    Path(path).unlink(missing_ok=True)


def run_chunked(
    step: Callable[[Any, int], Any],
    init: Callable[[], Any],
    total: int,
    chunk: int,
    path: str | Path | None = None,
    meta: dict | None = None,
    *,
    template: Any = None,
    done_of: Callable[[Any], int] = lambda state: int(state["done"]),
    on_chunk: Callable[[Any, int], None] | None = None,
    on_resume: Callable[[int], None] | None = None,
) -> Any:
    """Advance `state = step(state, end)` in chunks until `done_of(state) == total`, checkpointing each chunk.

    The state must keep one structure and shape throughout (preallocate what grows). It resumes from the
    checkpoint at `path` under the rule of `load_checkpoint` (`meta` should name what fixes the run and its
    shapes), else starts from `init()`; `template` (default: `init()`) is its structure for reading the file,
    for when `init` is costly. `step(state, end)` must bring the state to `end` done units; after every chunk the
    checkpoint is written, then `on_chunk(state, done)` called. The checkpoint stays when the run ends: a rerun
    returns at once; `remove_checkpoint(path)` once its results are written.
    """
    fresh = None
    if template is None:
        fresh = template = init()
    state = None if path is None else load_checkpoint(path, template, meta)
    if state is None:
        state = init() if fresh is None else fresh
    done = done_of(state)
    if done and on_resume is not None:
        on_resume(done)
    while done < total:
        end = min(done + chunk, total)
        state = jax.block_until_ready(step(state, end))
        done = done_of(state)
        if path is not None:
            save_checkpoint(path, state, meta)
        if on_chunk is not None:
            on_chunk(state, done)
    return state
