"""Files read and written, under fault (issue 18): mutated demo files never raise anything but FileFormatError
naming the file, unreadable files are named, the judges check demos against what they expect, and output files
get the mode the umask says."""

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from evil.demos import Demonstrations, env_params_to_dict, load_demos, save_demos
from evil.envs import make_env
from evil.io import FileFormatError, load_json, load_npz, load_params, save_csv, save_json, save_npz, save_params

SPEC = make_env("gridworld")
N, T = 3, 6


def _valid_arrays() -> dict[str, np.ndarray]:
    """A small file of the layout `rollout` writes: one-hot-ish obs, actions in range, a prefix mask."""
    rng = np.random.default_rng(0)
    lengths = np.array([T, 4, 1])
    mask = np.arange(T)[None, :] < lengths[:, None]
    obs = (rng.random((N, T, SPEC.obs_dim)) < 0.1).astype(np.float32) * mask[..., None]
    return {
        "obs": obs,
        "actions": (rng.integers(0, SPEC.action_dim, (N, T)) * mask).astype(np.int32),
        "next_obs": np.roll(obs, -1, axis=1),
        "rewards": (rng.random((N, T)) * mask).astype(np.float32),
        "mask": mask,
    }


def _write_valid(stem: Path) -> None:
    meta = dict(env="gridworld", dynamics="train", kind="demos", seed=0, expert_return=1.0)
    meta["env_params"] = env_params_to_dict(SPEC.train_params)
    save_demos(stem, Demonstrations.create(**_valid_arrays()), **meta)


def _load(stem: Path):
    return load_demos(stem, spec=SPEC, dynamics="train", kind="demos")


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**20), 10**20) | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)
DTYPES = ["float16", "float32", "float64", "int8", "int32", "int64", "uint8", "bool", "complex64", "<U3"]
SPECIAL = [np.nan, np.inf, -np.inf, -1, 4, 7, 1e30, 2**40, 0.5]


@st.composite
def mutations(draw):
    """One change to a valid file: a metadata key removed, retyped or its whole object replaced; an array
    reshaped, recast, given a special value, removed or added; or the bytes of either file damaged."""
    kind = draw(
        st.sampled_from(["meta_del", "meta_set", "meta_whole", "shape", "dtype", "value", "action", "arr_del", "bytes"])
    )
    meta_keys = ["schema_version", "env", "dynamics", "env_params", "seed", "num_trajectories", "horizon", "obs_dim"]
    meta_keys += ["action_dim", "discrete", "kind", "mean_return"]
    fields = ["obs", "actions", "next_obs", "rewards", "mask"]
    if kind == "meta_del":
        return kind, draw(st.sampled_from(meta_keys))
    if kind == "meta_set":
        return kind, (draw(st.sampled_from(meta_keys)), draw(json_values))
    if kind == "meta_whole":
        return kind, draw(json_values)
    if kind == "shape":
        how = draw(st.sampled_from(["drop_axis", "add_axis", "truncate", "empty"]))
        return kind, (draw(st.sampled_from(fields)), how, draw(st.integers(0, 2)))
    if kind == "dtype":
        return kind, (draw(st.sampled_from(fields)), draw(st.sampled_from(DTYPES)))
    if kind == "value":
        return kind, (draw(st.sampled_from(fields)), draw(st.integers(0, 10**6)), draw(st.sampled_from(SPECIAL)))
    if kind == "action":  # the case: an action out of the env's range
        return "value", ("actions", draw(st.integers(0, 10**6)), draw(st.integers(-3, 10)))
    if kind == "arr_del":
        return kind, draw(st.sampled_from(fields))
    which = draw(st.sampled_from([".npz", ".json"]))
    return kind, (which, draw(st.sampled_from(["truncate", "flip"])), draw(st.integers(0, 10**6)))


def _apply(stem: Path, mutation) -> None:
    kind, arg = mutation
    npz, js = stem.with_suffix(".npz"), stem.with_suffix(".json")
    try:  # an earlier change may have damaged a file beyond further structured changes: then keep it as it is
        meta = json.loads(js.read_text())
        with np.load(npz) as f:
            arrays = {k: f[k] for k in f.files}
    except Exception:
        meta, arrays = None, None
    if kind != "bytes" and (not isinstance(meta, dict) or arrays is None):
        return
    if kind in ("shape", "dtype", "value", "arr_del") and (arg if kind == "arr_del" else arg[0]) not in arrays:
        return
    if kind == "meta_del":
        meta.pop(arg, None)
    elif kind == "meta_set":
        meta[arg[0]] = arg[1]
    elif kind == "meta_whole":
        meta = arg
    elif kind == "shape":
        name, how, axis = arg
        a = arrays[name]
        axis = min(axis, a.ndim - 1)
        if a.ndim == 0 or (a.shape[axis] == 0 and how != "add_axis"):
            return  # nothing left to cut
        arrays[name] = {
            "drop_axis": lambda: a.take(0, axis=axis),
            "add_axis": lambda: a[..., None],
            "truncate": lambda: a.take(range(a.shape[axis] - 1), axis=axis),
            "empty": lambda: a.take([], axis=axis),
        }[how]()
    elif kind == "dtype":
        name, dtype = arg
        try:
            arrays[name] = arrays[name].astype(dtype)
        except (TypeError, ValueError):
            return  # e.g. text that does not parse as a number: no such file to write
    elif kind == "value":
        name, index, value = arg
        a = arrays[name].copy()
        if a.size == 0:
            return
        if a.dtype.kind == "b" or (
            a.dtype.kind in "iu"
            and (isinstance(value, float) or not np.iinfo(a.dtype).min <= value <= np.iinfo(a.dtype).max)
        ):
            a = a.astype(np.float64 if isinstance(value, float) else np.int64)  # where the value does not fit
        a.reshape(-1)[index % a.size] = value
        arrays[name] = a
    elif kind == "arr_del":
        del arrays[arg]
    if kind != "bytes":
        js.write_text(json.dumps(meta))
        np.savez(npz, **arrays)
        return
    suffix, how, pos = arg
    path = stem.with_suffix(suffix)
    blob = bytearray(path.read_bytes())
    if not blob:
        return  # already empty
    if how == "truncate":
        blob = blob[: pos % len(blob)]
    else:
        blob[pos % len(blob)] ^= 0xFF
    path.write_bytes(bytes(blob))


@pytest.fixture(scope="module")
def valid_stem(tmp_path_factory):
    stem = tmp_path_factory.mktemp("valid") / "train_demos"
    _write_valid(stem)
    _load(stem)  # the unmutated file loads: the property below is not vacuous
    return stem


@settings(
    max_examples=250,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(changes=st.lists(mutations(), min_size=1, max_size=3))
@example(changes=[("value", ("actions", 5, 7))])  # Gridworld action 7 of 4
@example(changes=[("meta_set", ("dynamics", "test"))])
@example(changes=[("dtype", ("actions", "float32")), ("shape", ("actions", "add_axis", 0))])  # continuous actions
@example(changes=[("meta_set", ("num_trajectories", "3"))])
def test_mutated_demo_files_raise_only_file_format_errors_naming_the_file(valid_stem, changes):
    work = Path(tempfile.mkdtemp())
    try:
        stem = work / "train_demos"
        for suffix in (".npz", ".json"):
            shutil.copy(valid_stem.with_suffix(suffix), stem.with_suffix(suffix))
        for change in changes:
            _apply(stem, change)
        try:
            demos = _load(stem)
        except FileFormatError as exc:
            assert str(stem.with_suffix(".npz")) in str(exc) or str(stem.with_suffix(".json")) in str(exc), exc
            return
        # What loads is usable: the env's sizes, actions in range, finite values, non-empty prefix masks.
        assert demos.obs.shape == (demos.num_trajectories, demos.horizon, SPEC.obs_dim)
        assert demos.actions.shape == demos.mask.shape and np.issubdtype(demos.actions.dtype, np.integer)
        assert demos.actions.min() >= 0 and demos.actions.max() < SPEC.action_dim
        for k in ("obs", "next_obs", "rewards"):
            assert np.isfinite(getattr(demos, k)).all()
        assert demos.mask[:, 0].all() and not (demos.mask[:, 1:] & ~demos.mask[:, :-1]).any()
        assert demos.meta["dynamics"] == "train" and demos.meta["env"] == "gridworld"
    finally:
        shutil.rmtree(work)


def test_unreadable_files_are_named(tmp_path, monkeypatch, valid_stem):
    """Permission denied (faked: the tests may run as root, who reads anything) is a FileFormatError too."""

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    js, npz = valid_stem.with_suffix(".json"), valid_stem.with_suffix(".npz")
    params = save_params(tmp_path / "p.msgpack", {"w": np.zeros(2, np.float32)})
    monkeypatch.setattr(Path, "read_text", denied)
    monkeypatch.setattr(Path, "read_bytes", denied)
    monkeypatch.setattr(np, "load", denied)
    with pytest.raises(FileFormatError, match=f"{js}: cannot read the file \\(Permission denied\\)"):
        load_json(js)
    with pytest.raises(FileFormatError, match=f"{npz}: cannot read the file \\(Permission denied\\)"):
        load_npz(npz)
    with pytest.raises(FileFormatError, match=f"{params}: cannot read the file"):
        load_params(params, {"w": np.zeros(2, np.float32)})
    with pytest.raises(FileFormatError, match=f"{js}: cannot read"):
        load_demos(valid_stem)


def test_the_judges_read_demos_of_the_dynamics_they_judge(tmp_path, monkeypatch):
    """`pipeline.judge.demos_of` passes the env spec, dynamics and kind: train demos whose json says `test`, or
    the test demos copied over the train ones, stop the judge with the file named."""
    import pipeline.judge as judge

    monkeypatch.setattr(judge, "DATA", tmp_path)
    stem = tmp_path / "experts" / "gridworld" / "train_demos"
    _write_valid(stem)
    assert judge.demos_of(SPEC, "train", "demos").num_trajectories == N
    meta = json.loads(stem.with_suffix(".json").read_text())
    stem.with_suffix(".json").write_text(json.dumps({**meta, "dynamics": "test"}))
    with pytest.raises(FileFormatError, match=f"{stem}.json.*dynamics 'test', expected 'train'"):
        judge.demos_of("gridworld", "train", "demos")  # a name alone still checks the dynamics
    test_params = env_params_to_dict(SPEC.test_params)
    stem.with_suffix(".json").write_text(json.dumps({**meta, "env_params": test_params}))
    with pytest.raises(FileFormatError, match=f"{stem}.json.*env param 'walls'"):
        judge.demos_of(SPEC, "train", "demos")
    stem.with_suffix(".json").write_text(json.dumps(meta))
    with np.load(stem.with_suffix(".npz")) as f:
        arrays = {k: f[k] for k in f.files}
    np.savez(stem.with_suffix(".npz"), **{**arrays, "actions": arrays["actions"] + 7})
    with pytest.raises(FileFormatError, match=f"{stem}.npz.*holds action"):
        judge.demos_of(SPEC, "train", "demos")


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_written_files_have_the_mode_the_umask_says(tmp_path, umask):
    """Atomic writes go through a mkstemp file (mode 0600); the file renamed into place must read as open()
    would have made it."""
    old = os.umask(umask)
    try:
        paths = [
            save_json(tmp_path / "a.json", {"x": 1}),
            save_npz(tmp_path / "a.npz", x=np.zeros(2)),
            save_params(tmp_path / "a.msgpack", {"w": np.zeros(2, np.float32)}),
            save_csv(tmp_path / "a.csv", {"x": [1, 2]}),
        ]
    finally:
        os.umask(old)
    for path in paths:
        assert path.stat().st_mode & 0o777 == 0o666 & ~umask, path


@pytest.mark.parametrize("kind", ["json", "npz", "csv"])
def test_a_write_killed_half_way_leaves_the_old_file_and_no_partial_one(tmp_path, monkeypatch, kind):
    """The failure is injected after half of the bytes reached the temp file: the old file stays whole and
    readable, no half-written file is left under the final name or beside it (a later read sees old or new,
    never a mix)."""
    import evil.io as io

    path = tmp_path / f"out.{kind}"
    save = {
        "json": lambda: io.save_json(path, {"a": list(range(100))}),
        "npz": lambda: io.save_npz(path, a=np.arange(1000)),
        "csv": lambda: io.save_csv(path, {"a": np.arange(1000)}),
    }[kind]
    save()
    old = path.read_bytes()
    real_fsync = os.fsync

    def killed(fd):  # the data is in the temp file, the rename has not happened: die here
        os.ftruncate(fd, max(1, os.fstat(fd).st_size // 2))
        raise KeyboardInterrupt

    monkeypatch.setattr(io.os, "fsync", killed)
    with pytest.raises(KeyboardInterrupt):
        save()
    monkeypatch.setattr(io.os, "fsync", real_fsync)
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]
