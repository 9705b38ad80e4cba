"""The only file I/O in `evil/`: atomic writes and validating loads of arrays, parameters and JSON.

Every writer writes to a temporary file in the target directory and renames it into place, so a crash never
leaves a half-written file. Every loader names the file in its errors.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from flax import serialization


class FileFormatError(ValueError):
    """A file on disk is missing, unreadable or does not hold what it should; the message names the file."""


def _atomic_write(path: str | Path, write: Callable[[Any], None], mode: str = "wb") -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the mode open() would
        with os.fdopen(fd, mode) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    """The process umask, read without changing it where /proc allows (os.umask sets while it reads)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _finite_or_null(obj: Any) -> Any:
    """Strict JSON has no NaN/inf: write them as null (a number that was not measured)."""
    if isinstance(obj, float | np.floating):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.ndarray):
        return _finite_or_null(obj.tolist())
    if isinstance(obj, dict):
        return {k: _finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_or_null(v) for v in obj]
    return obj


def save_json(path: str | Path, obj: Any) -> Path:
    text = json.dumps(_finite_or_null(obj), indent=2, allow_nan=False, default=_json_default)
    return _atomic_write(path, lambda fh: fh.write(text + "\n"), mode="w")


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if hasattr(x, "__array__"):
        return np.asarray(x).tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def load_json(path: str | Path) -> Any:
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: file not found")
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot read the file ({exc.strerror or exc})") from exc
    try:
        return json.loads(text.decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise FileFormatError(f"{path}: not valid JSON ({exc})") from exc


def save_npz(path: str | Path, **arrays: Any) -> Path:
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    return _atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))


def load_npz(path: str | Path) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: file not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except PermissionError as exc:
        raise FileFormatError(f"{path}: cannot read the file ({exc.strerror or exc})") from exc
    except Exception as exc:  # a damaged archive raises zipfile, zlib, OS and numpy errors alike
        raise FileFormatError(f"{path}: not a readable .npz archive (truncated or corrupt?): {exc}") from exc


def save_params(path: str | Path, params: Any) -> Path:
    """Flax msgpack of any pytree of arrays."""
    blob = serialization.to_bytes(params)
    return _atomic_write(path, lambda fh: fh.write(blob))


def load_params(path: str | Path, template: Any, allow_nonfinite: bool = False) -> Any:
    """Restore a pytree saved by `save_params` into the structure of `template`; checks shapes and finiteness."""
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: file not found")
    try:
        blob = path.read_bytes()
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot read the file ({exc.strerror or exc})") from exc
    try:
        restored = serialization.from_bytes(template, blob)
    except Exception as exc:  # msgpack raises several types for corrupt input
        raise FileFormatError(f"{path}: cannot restore parameters ({type(exc).__name__}: {exc})") from exc
    import jax

    for (kp, want), got in zip(jax.tree_util.tree_leaves_with_path(template), jax.tree.leaves(restored), strict=True):
        name = jax.tree_util.keystr(kp)
        if np.shape(want) != np.shape(got):
            raise FileFormatError(f"{path}: parameter {name} has shape {np.shape(got)}, expected {np.shape(want)}")
        if not allow_nonfinite and np.issubdtype(np.asarray(got).dtype, np.floating) and not np.all(np.isfinite(got)):
            raise FileFormatError(f"{path}: parameter {name} contains NaN or inf")
    return restored


def save_csv(path: str | Path, columns: dict[str, Any]) -> Path:
    """Write equal-length columns as CSV with a header row."""
    names = list(columns)
    cols = [np.asarray(columns[n]).reshape(-1) for n in names]
    if len({len(c) for c in cols}) > 1:
        raise ValueError(f"CSV columns for {path} have different lengths: {[len(c) for c in cols]}")
    lines = [",".join(names)]
    for row in zip(*cols, strict=True):
        lines.append(",".join(_fmt(v) for v in row))
    return _atomic_write(path, lambda fh: fh.write("\n".join(lines) + "\n"), mode="w")


def _fmt(v) -> str:
    if isinstance(v, np.integer | int):
        return str(int(v))
    v = float(v)
    return "nan" if not np.isfinite(v) else repr(v)


def save_reward(path_stem: str | Path, reward, params: Any, **meta: Any) -> tuple[Path, Path]:
    """A learned reward as `<stem>.msgpack` (weights) + `<stem>.json` (how to rebuild the network, and `meta`)."""
    stem = Path(path_stem)
    spec = {
        "schema_version": 1,
        "obs_dim": reward.obs_dim,
        "action_dim": reward.action_dim,
        "discrete": reward.discrete,
        "state_action": reward.state_action,
        "hidden": list(reward.net.hidden),
        "activation": reward.net.activation,
        "scale": reward.scale,
        **meta,
    }
    if reward.net.basis != "identity":  # absent means identity, so rewards saved before the option read the same
        spec["basis"] = reward.net.basis
    return save_params(stem.with_suffix(".msgpack"), params), save_json(stem.with_suffix(".json"), spec)


def _check_reward_meta(path: Path, meta: Any) -> None:
    """Types and values of a reward's metadata, so a bad file fails here and not inside flax."""
    from evil.networks import ACTIVATIONS, REWARD_BASES

    def count(x, low):
        return isinstance(x, int) and not isinstance(x, bool) and x >= low

    required = ("schema_version", "obs_dim", "action_dim", "discrete", "state_action", "hidden", "activation")
    missing = [k for k in required if not isinstance(meta, dict) or k not in meta]
    if missing:
        raise FileFormatError(f"{path}: reward metadata is missing keys {missing}")
    if meta["schema_version"] != 1 or isinstance(meta["schema_version"], bool):
        raise FileFormatError(f"{path}: schema_version {meta['schema_version']!r} is not supported (expected 1)")
    checks = {
        "obs_dim": (lambda x: count(x, 1), "an integer >= 1"),
        "action_dim": (lambda x: count(x, 1), "an integer >= 1"),
        "discrete": (lambda x: isinstance(x, bool), "true or false"),
        "state_action": (lambda x: isinstance(x, bool), "true or false"),
        "hidden": (lambda x: isinstance(x, list) and all(count(h, 1) for h in x), "a list of layer widths >= 1"),
        "activation": (lambda x: isinstance(x, str) and x in ACTIVATIONS, f"one of {sorted(ACTIVATIONS)}"),
        "scale": (
            lambda x: isinstance(x, int | float) and not isinstance(x, bool) and np.isfinite(x),
            "a finite number",
        ),
        "env": (lambda x: isinstance(x, str), "a string"),
    }
    for key, (ok, what) in checks.items():
        if key in meta and not ok(meta[key]):
            raise FileFormatError(f"{path}: reward metadata {key!r} should be {what}, found {meta[key]!r}")
    basis = meta.get("basis", "identity")  # rewards saved before the option existed are identity
    if basis not in REWARD_BASES:
        raise FileFormatError(f"{path}: reward basis {basis!r} is not one of {list(REWARD_BASES)}")


def _check_reward_env(path: Path, meta: dict, env: str | None, spec) -> None:
    """The reward against the env it is to be used on: its name, observation size and actions."""
    want = env if env is not None else spec.name
    if "env" not in meta:
        raise FileFormatError(f"{path}: reward metadata has no 'env' key (expected {want!r}); cannot check it")
    if meta["env"] != want:
        raise FileFormatError(f"{path}: the reward was learned on {meta['env']!r}, expected env {want!r}")
    if spec is None:
        return
    found = (meta["obs_dim"], meta["action_dim"], meta["discrete"])
    expected = (spec.obs_dim, spec.action_dim, spec.discrete)
    if found != expected:
        raise FileFormatError(
            f"{path}: the reward takes (obs_dim, action_dim, discrete) = {found}, env {spec.name!r} has {expected}"
        )


def load_reward(path_stem: str | Path, env: str | None = None, spec=None):
    """-> (LearnedReward, params, meta). Errors name the file. With `env` (a name) or `spec` (an `EnvSpec`), the
    reward must have been learned on that env, with its observation and action sizes."""
    from evil.networks import RewardMLP
    from evil.rewards import LearnedReward

    stem = Path(path_stem)
    if stem.suffix in (".msgpack", ".json"):
        stem = stem.with_suffix("")
    meta_path = stem.with_suffix(".json")
    meta = load_json(meta_path)
    _check_reward_meta(meta_path, meta)
    if env is not None or spec is not None:
        _check_reward_env(meta_path, meta, env, spec)
    reward = LearnedReward(
        RewardMLP(tuple(meta["hidden"]), meta["activation"], basis=meta.get("basis", "identity")),
        int(meta["obs_dim"]),
        int(meta["action_dim"]),
        bool(meta["discrete"]),
        bool(meta["state_action"]),
        float(meta.get("scale", 1.0)),
    )
    import jax

    params = load_params(stem.with_suffix(".msgpack"), reward.init(jax.random.PRNGKey(0)))
    return reward, params, meta
