"""pipeline.resumable: a stage's finished tasks are kept, so a killed or interrupted stage reruns only the rest, to
the results (and files) an uninterrupted run gives; damaged, foreign and stale results are never resumed."""

from __future__ import annotations

import dataclasses
import functools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from pipeline.resumable import RESULT, TaskStore, label, map_resumable

REPO = Path(__file__).resolve().parents[1]


@dataclasses.dataclass(frozen=True)
class Cfg:
    lr: float = 0.1
    seeds: tuple = (0, 1, 2)


def result_of(calls: str, task) -> dict:
    """A task's result with every kind a stage returns; records the call (module level: workers unpickle it)."""
    with open(calls, "a") as fh:
        fh.write(f"{label(task)}\n")
    seed = task if isinstance(task, int) else 7
    rng = np.random.default_rng(seed)
    return {
        "seed": seed,
        "returns": rng.normal(size=(3, 2)).astype(np.float32),
        "steps": np.arange(4, dtype=np.int32),
        "factor": np.float32(rng.normal()),  # a numpy scalar stays one, of its dtype
        "jax": jnp.asarray([1.5, 2.5]),
        "pair": (1, "two"),
        "none": None,
        "nan": float("nan"),
        "nested": {"list": [0.1, {"x": np.float64(0.3)}], "flag": True},
    }


def slow_after_first(calls: str, task) -> dict:
    if task != 0:
        time.sleep(30)  # the kill lands here
    return result_of(calls, task)


def writes_a_file(calls: str, root: Path, task) -> dict:
    out = root / "data" / f"seed{task}" / "reward.msgpack"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(bytes([task]) * 8)
    return result_of(calls, task)


def calls_in(path: Path) -> list[str]:
    return path.read_text().split() if path.exists() else []


def same(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, (np.ndarray, np.generic)) or hasattr(a, "__array__"):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, float) and np.isnan(a):
        return isinstance(b, float) and np.isnan(b)
    return type(a) is type(b) and a == b


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("EVIL_WORKERS", "1")
    return tmp_path


def test_results_come_back_with_their_types_and_dtypes(in_tmp):
    store = TaskStore.open("stage", "env-method", Cfg())
    got = map_resumable(functools.partial(result_of, str(in_tmp / "calls")), [0, (1, "val"), "probe"], store)
    for task, r in zip([0, (1, "val"), "probe"], got, strict=True):
        want = result_of(str(in_tmp / "other"), task)
        assert same(want, r), (task, r)
    assert isinstance(got[0]["factor"], np.float32) and isinstance(got[0]["nested"]["list"][1]["x"], np.float64)
    assert sorted(p.name for p in store.root.iterdir()) == ["1-val", "probe", "seed0"]
    store.clear()
    assert not (in_tmp / "checkpoints" / "tasks" / "stage").exists(), "nothing left once the outputs are in place"


def test_an_interrupted_map_reruns_only_the_missing_tasks(in_tmp, capsys):
    calls = in_tmp / "calls"
    clean = map_resumable(functools.partial(result_of, str(calls)), [0, 1, 2], TaskStore.open("s", "t", Cfg(lr=9.0)))

    def interrupted(task):
        if task == 2:
            raise KeyboardInterrupt
        return result_of(str(calls), task)

    store = TaskStore.open("s", "t", Cfg())
    calls.unlink()
    with pytest.raises(KeyboardInterrupt):
        map_resumable(interrupted, [0, 1, 2], store)
    assert calls_in(calls) == ["seed0", "seed1"]
    resumed = map_resumable(functools.partial(result_of, str(calls)), [0, 1, 2], store)
    assert calls_in(calls) == ["seed0", "seed1", "seed2"]  # only the missing task ran again
    assert "s@t: resuming, 2 of 3 tasks kept from an interrupted run (seed0, seed1)" in capsys.readouterr().err
    assert all(same(a, b) for a, b in zip(clean, resumed, strict=True))


def test_a_killed_stage_keeps_its_finished_tasks(in_tmp):
    """SIGKILL of a stand-in stage while its second task runs: the first task's result survives, whole."""
    calls = in_tmp / "calls"
    script = (
        "import functools\n"
        "from pipeline.resumable import TaskStore, map_resumable\n"
        "from tests.test_resumable import Cfg, slow_after_first\n"
        f"map_resumable(functools.partial(slow_after_first, {str(calls)!r}), [0, 1, 2], "
        "TaskStore.open('s', 't', Cfg()))\n"
    )
    env = {**os.environ, "EVIL_WORKERS": "1", "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=in_tmp, env=env)
    kept = in_tmp / "checkpoints" / "tasks" / "s" / "t"
    deadline = time.time() + 120
    while time.time() < deadline and not list(kept.glob(f"*/seed0/{RESULT}")):
        assert proc.poll() is None, "the stand-in stage ended before its first task was kept"
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert calls_in(calls) == ["seed0"]
    map_resumable(functools.partial(result_of, str(calls)), [0, 1, 2], TaskStore.open("s", "t", Cfg()))
    assert calls_in(calls) == ["seed0", "seed1", "seed2"]


def test_files_of_kept_tasks_are_copied_and_a_cut_tasks_leftovers_removed(in_tmp):
    calls = in_tmp / "calls"
    store = TaskStore.open("s", "t", Cfg())
    cut = store.files(1) / "data" / "seed1" / "reward.msgpack"  # a task killed mid-way: files, no result
    cut.parent.mkdir(parents=True)
    cut.write_bytes(b"half")
    (store.files(1) / "stray.txt").write_text("from the cut run")
    map_resumable(functools.partial(writes_a_file, str(calls)), [0, 1], store, with_files=True)
    assert calls_in(calls) == ["seed0", "seed1"]
    dest = in_tmp / "staging"
    store.copy_files([0, 1], dest)
    assert sorted(str(p.relative_to(dest)) for p in dest.rglob("*") if p.is_file()) == [
        "data/seed0/reward.msgpack",
        "data/seed1/reward.msgpack",
    ]
    assert (dest / "data/seed1/reward.msgpack").read_bytes() == bytes([1]) * 8
    assert store.files(0).is_dir(), "copied, not moved: a rerun before the commit still finds the task whole"


def test_damaged_and_foreign_results_are_discarded_with_a_message(in_tmp, capsys):
    calls = in_tmp / "calls"
    store = TaskStore.open("s", "t", Cfg())
    map_resumable(functools.partial(result_of, str(calls)), [0, 1], store)
    damaged = store.folder(0) / RESULT
    damaged.write_bytes(damaged.read_bytes()[:100])  # truncated
    foreign = store.folder(1) / RESULT
    scratch = TaskStore("s", "t", in_tmp / "elsewhere")  # a whole result of another task, copied over this one's
    scratch.save(0, {"x": 1})
    os.replace(scratch.folder(0) / RESULT, foreign)
    calls.unlink()
    map_resumable(functools.partial(result_of, str(calls)), [0, 1], store)
    assert calls_in(calls) == ["seed0", "seed1"]
    err = capsys.readouterr().err
    assert f"{damaged}: not a readable task result" in err and "the task runs again" in err
    assert f"{foreign}: written for" in err and "'task': 'seed0'" in err


def test_other_settings_inputs_or_code_never_resume_and_their_folders_go(in_tmp, monkeypatch):
    demos = in_tmp / "demos.npz"
    demos.write_bytes(b"v1")
    first = TaskStore.open("s", "t", Cfg(), inputs=[demos])
    map_resumable(functools.partial(result_of, str(in_tmp / "calls")), [0], first)
    assert first.load(0) is not None
    assert TaskStore.open("s", "t", Cfg(), inputs=[demos]).root == first.root  # the same run: resumes
    demos.write_bytes(b"v2")
    changed_input = TaskStore.open("s", "t", Cfg(), inputs=[demos])
    assert changed_input.root != first.root and not first.root.exists()
    changed_cfg = TaskStore.open("s", "t", Cfg(lr=0.2), inputs=[demos])
    assert changed_cfg.root != changed_input.root
    monkeypatch.setattr("pipeline.resumable._pipeline_digest", lambda: "other code")
    assert TaskStore.open("s", "t", Cfg(lr=0.2), inputs=[demos]).root != changed_cfg.root


def test_a_result_that_cannot_be_stored_is_refused_by_name(in_tmp):
    store = TaskStore.open("s", "t", Cfg())
    with pytest.raises(TypeError, match="holds a object"):
        store.save(0, {"x": object()})
    with pytest.raises(TypeError, match="mapping keys must be strings"):
        store.save(0, {1: 2})
