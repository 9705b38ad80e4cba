"""A stage's independent tasks (its seeds, the halves of a family), each kept as it finishes, so a killed stage resumes.

`map_resumable(fn, tasks, store)` is `pipeline.common.map_seeds` with memory: every task's result, and the files it
wrote, go under `checkpoints/tasks/<stage>/<target>/<fingerprint>/<task>/` the moment the task finishes. A rerun with
the same settings, inputs and code (the fingerprint) finds them and runs only the tasks that are missing; a rerun with
anything else changed finds another folder (and removes the stale one). Once the stage's outputs are in place
(`pipeline.common.Staging.commit`), `store.clear()` removes the folder.

A task counts as done only once its `result.npz` exists: written last and atomically (evil.io), so a task killed at
any moment leaves either nothing or a whole result, and a rerun first removes what a cut task left. A result that
cannot be read (damaged) or that was written for another stage, target or fingerprint (copied there, say) is
discarded with a message and its task runs again. Results are stored without pickle: the structure as JSON, every
array (and numpy scalar) in the same `.npz`, read back with its dtype, so an output assembled from a resumed result
is the one an uninterrupted run writes; both paths read the results back from disk.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import shutil
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from evil.checkpoint import CHECKPOINTS, file_digest, fingerprint
from evil.io import FileFormatError, load_npz, save_npz
from pipeline.common import map_seeds

TASKS = CHECKPOINTS / "tasks"
RESULT = "result.npz"
_TAGS = ("__array__", "__tuple__")


def _pipeline_digest() -> str:
    """The stage scripts' own code (the library's is in every fingerprint already): other code, other results."""
    return file_digest(*sorted(Path(__file__).resolve().parent.glob("*.py")))


def _inputs_digest(inputs: Iterable[str | Path]) -> dict[str, str]:
    """Each input file's digest, a folder's files each; a missing one counts as such (the stage's checks refuse it)."""
    out = {}
    for path in sorted(Path(p) for p in inputs):
        files = sorted(f for f in path.rglob("*") if f.is_file()) if path.is_dir() else [path]
        for f in files:
            out[str(f)] = file_digest(f) if f.is_file() else "missing"
    return out


def label(task: Any) -> str:
    """A task's folder name: `seed3` for a seed, `0-val` for (seed, half), the string itself for a name."""
    if isinstance(task, tuple):
        return "-".join(str(t) for t in task)
    return f"seed{task}" if isinstance(task, int) else str(task)


def _encode(obj: Any, arrays: dict[str, np.ndarray]) -> Any:
    """`obj` as JSON-able structure, its arrays and numpy scalars moved into `arrays` (keys a0, a1, ...)."""
    if isinstance(obj, dict):
        if not all(isinstance(k, str) for k in obj) or any(k in _TAGS for k in obj):
            raise TypeError(f"a task result's mapping keys must be strings other than {_TAGS}: {list(obj)[:5]}")
        return {k: _encode(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_encode(v, arrays) for v in obj]
    if isinstance(obj, tuple):
        return {"__tuple__": [_encode(v, arrays) for v in obj]}
    # numpy scalars before Python's: np.float64 is a float, np.bool_ is not a bool, and each keeps its dtype here
    if isinstance(obj, np.generic) or hasattr(obj, "__array__"):  # numpy and jax arrays, numpy scalars
        name = f"a{len(arrays)}"
        arrays[name] = np.asarray(obj)
        return {"__array__": name, "scalar": isinstance(obj, np.generic)}
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"a task result holds a {type(obj).__name__}, which cannot be stored")


def _decode(doc: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(doc, list):
        return [_decode(v, arrays) for v in doc]
    if isinstance(doc, dict):
        if "__array__" in doc:
            a = arrays[doc["__array__"]]
            return a[()] if doc["scalar"] else a
        if "__tuple__" in doc:
            return tuple(_decode(v, arrays) for v in doc["__tuple__"])
        return {k: _decode(v, arrays) for k, v in doc.items()}
    return doc


@dataclasses.dataclass(frozen=True)
class TaskStore:
    """Where one stage target's finished tasks are kept; picklable, so the workers write their own results."""

    stage: str
    target: str
    root: Path

    @classmethod
    def open(cls, stage: str, target: str, cfg, inputs: Iterable[str | Path] = ()) -> TaskStore:
        """The store of this run: fingerprinted by the whole config, the digests of `inputs` (files or folders the
        tasks read) and the code of evil/ and pipeline/. Folders of other fingerprints are removed: no later run of
        this target can resume them (a sweep's experiments run in their own workspaces)."""
        fp = fingerprint(stage, target, dataclasses.asdict(cfg), _inputs_digest(inputs), _pipeline_digest())
        base = TASKS / stage / target
        if base.is_dir():
            for other in base.iterdir():
                if other.name != fp:
                    shutil.rmtree(other, ignore_errors=True)
        return cls(stage, target, base / fp)

    @property
    def name(self) -> str:
        return f"{self.stage}@{self.target}"

    def folder(self, task: Any) -> Path:
        return self.root / label(task)

    def files(self, task: Any) -> Path:
        """The root a task writes its output files under (their final relative paths, as under a staging folder)."""
        return self.folder(task) / "files"

    def _meta(self, task: Any) -> dict:
        return {"stage": self.stage, "target": self.target, "fingerprint": self.root.name, "task": label(task)}

    def save(self, task: Any, result: Any) -> None:
        arrays: dict[str, np.ndarray] = {}
        doc = json.dumps(_encode(result, arrays), allow_nan=True)
        save_npz(self.folder(task) / RESULT, __meta__=json.dumps(self._meta(task)), __doc__=doc, **arrays)

    def load(self, task: Any) -> Any | None:
        """The task's kept result, or None (none kept; or a damaged or foreign one, discarded with a message)."""
        path = self.folder(task) / RESULT
        if not path.exists():
            return None
        try:
            arrays = load_npz(path)
            meta, doc = json.loads(str(arrays.pop("__meta__"))), json.loads(str(arrays.pop("__doc__")))
            if meta != self._meta(task):
                print(f"{path}: written for {meta}, not this run: discarding it; the task runs again", file=sys.stderr)
                shutil.rmtree(self.folder(task), ignore_errors=True)
                return None
            return _decode(doc, arrays)
        except (FileFormatError, KeyError, TypeError, ValueError) as exc:
            print(f"{path}: not a readable task result ({exc}): discarding it; the task runs again", file=sys.stderr)
            shutil.rmtree(self.folder(task), ignore_errors=True)
            return None

    def copy_files(self, tasks: Iterable[Any], dest: Path) -> None:
        """Every task's files into `dest` (a staging folder), at their relative paths. Copied, not moved: until the
        stage commits, a rerun still finds each task whole."""
        for task in tasks:
            src = self.files(task)
            if src.is_dir():
                shutil.copytree(src, dest, dirs_exist_ok=True)

    def clear(self) -> None:
        """After the stage's outputs are in place: nothing is left to resume."""
        shutil.rmtree(self.root, ignore_errors=True)
        for parent in (self.root.parent, self.root.parent.parent):
            try:
                parent.rmdir()  # only if empty
            except OSError:
                break


def _run_task(fn: Callable, store: TaskStore, with_files: bool, task: Any) -> None:
    """In a worker: run one task from a clean folder (a cut task's leftovers removed), keep its result last."""
    shutil.rmtree(store.folder(task), ignore_errors=True)
    result = fn(store.files(task), task) if with_files else fn(task)
    store.save(task, result)


def map_resumable(fn: Callable, tasks: Iterable[Any], store: TaskStore, with_files: bool = False) -> list:
    """`[fn(task) for task in tasks]` (or `fn(root, task)` with `with_files`: the task writes files under `root`,
    see `TaskStore.copy_files`), over worker processes (`map_seeds`), skipping the tasks `store` kept from an
    interrupted run. The results, in task order, are read back from the store, resumed or not."""
    tasks = list(tasks)
    kept = [t for t in tasks if store.load(t) is not None]
    if kept:
        print(
            f"{store.name}: resuming, {len(kept)} of {len(tasks)} tasks kept from an interrupted run "
            f"({', '.join(label(t) for t in kept)})",
            file=sys.stderr,
        )
    missing = [t for t in tasks if t not in kept]
    map_seeds(functools.partial(_run_task, fn, store, with_files), missing)
    results = [store.load(t) for t in tasks]
    lost = [label(t) for t, r in zip(tasks, results, strict=True) if r is None]
    if lost:
        raise RuntimeError(f"{store.name}: the results of tasks {lost} went missing from {store.root} during the run")
    return results
