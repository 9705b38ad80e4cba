"""Validation of demonstration files for `evil.demos.load_demos`: metadata schema, arrays, and what the caller
expects (env spec, dynamics, env params, kind). Every check raises `FileFormatError` naming the file, what was
expected and what was found; a valid file passes every check unchanged.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from evil.io import FileFormatError

SCHEMA_VERSION = 1
FIELDS = ("obs", "actions", "next_obs", "rewards", "mask")
REQUIRED_META = ("schema_version", "env", "dynamics", "env_params", "seed", "num_trajectories", "horizon")
REGENERATE = "regenerate the demonstrations with `dvc repro experts`"


def _int(x: Any, low: int | None = None) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and (low is None or x >= low)


# key -> (check, what it should be); optional keys are checked only when present (older files lack them)
META_TYPES = {
    "schema_version": (_int, "an integer"),
    "env": (lambda x: isinstance(x, str), "a string"),
    "dynamics": (lambda x: isinstance(x, str), "a string"),
    "env_params": (lambda x: isinstance(x, dict), "an object of env parameters"),
    "seed": (_int, "an integer"),
    "num_trajectories": (lambda x: _int(x, 1), "an integer >= 1"),
    "horizon": (lambda x: _int(x, 1), "an integer >= 1"),
    "obs_dim": (lambda x: _int(x, 1), "an integer >= 1"),
    "action_dim": (lambda x: _int(x, 0), "an integer >= 0"),
    "discrete": (lambda x: isinstance(x, bool), "true or false"),
    "kind": (lambda x: isinstance(x, str), "a string"),
}


def _short(x: Any, limit: int = 80) -> str:
    text = repr(x)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_meta(path: Path, meta: Any) -> None:
    """The metadata's schema: a JSON object with the required keys, each of the right type."""
    if not isinstance(meta, dict):
        raise FileFormatError(f"{path}: expected a JSON object of metadata, got {type(meta).__name__}")
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise FileFormatError(f"{path}: metadata is missing keys {missing}")
    if not _int(meta["schema_version"]) or meta["schema_version"] != SCHEMA_VERSION:
        raise FileFormatError(
            f"{path}: schema_version {_short(meta['schema_version'])} is not supported (expected {SCHEMA_VERSION}); "
            + REGENERATE
        )
    for key, (ok, what) in META_TYPES.items():
        if key in meta and not ok(meta[key]):
            raise FileFormatError(f"{path}: metadata {key!r} should be {what}, found {_short(meta[key])}")


def _env_params_dict(env_params) -> dict:
    return {k: np.asarray(v).tolist() for k, v in dataclasses.asdict(env_params).items()}


def check_expected(
    path: Path,
    meta: dict,
    env: str | None = None,
    spec=None,
    dynamics: str | None = None,
    kind: str | None = None,
    env_params=None,
) -> None:
    """What the caller expects: the env (by name or `EnvSpec`), the dynamics and their env params, the kind."""
    for want in {env, getattr(spec, "name", None)} - {None}:
        if meta["env"] != want:
            raise FileFormatError(f"{path}: demonstrations are for env {meta['env']!r}, expected {want!r}")
    if dynamics is not None and meta["dynamics"] != dynamics:
        raise FileFormatError(
            f"{path}: demonstrations are of dynamics {meta['dynamics']!r}, expected {dynamics!r} "
            f"(were another dynamics' demos copied here?); {REGENERATE}"
        )
    if kind is not None and "kind" in meta and meta["kind"] != kind:
        raise FileFormatError(f"{path}: demonstrations are of kind {meta['kind']!r}, expected {kind!r}")
    if env_params is None and spec is not None and dynamics is not None:
        try:
            env_params = spec.params(dynamics)
        except ValueError:
            env_params = None  # an env without these dynamics: nothing to compare with
    if env_params is not None:
        _check_env_params(path, meta["env_params"], _env_params_dict(env_params), dynamics)


def _check_env_params(path: Path, found: dict, expected: dict, dynamics: str | None) -> None:
    of = f" (the {dynamics} dynamics)" if dynamics else ""
    if set(found) != set(expected):
        raise FileFormatError(
            f"{path}: metadata env_params has keys {sorted(found)}, expected {sorted(expected)}{of}; {REGENERATE}"
        )
    for k, want in expected.items():
        want_a = np.asarray(want, np.float64)
        try:
            got_a = np.asarray(found[k], np.float64)
            same = got_a.shape == want_a.shape and np.allclose(got_a, want_a, rtol=1e-6, atol=0.0, equal_nan=True)
        except (TypeError, ValueError):
            same = False
        if not same:
            raise FileFormatError(
                f"{path}: env param {k!r} is {_short(found[k])} in the metadata, expected {_short(want)}{of}: "
                f"the demonstrations come from other dynamics; {REGENERATE}"
            )


def check_arrays(path: Path, data: dict[str, np.ndarray], meta: dict, spec=None) -> None:
    """Shapes, dtypes and values of the arrays, against the metadata and (given) the env spec."""
    absent = [k for k in FIELDS if k not in data]
    if absent:
        raise FileFormatError(f"{path}: missing arrays {absent} (found {sorted(data)})")
    n, t = meta["num_trajectories"], meta["horizon"]
    obs, act = data["obs"], data["actions"]
    if obs.ndim != 3 or obs.shape[:2] != (n, t):
        raise FileFormatError(f"{path}: 'obs' has shape {obs.shape}, expected ({n}, {t}, obs_dim) per the metadata")
    if data["next_obs"].shape != obs.shape:
        raise FileFormatError(f"{path}: 'next_obs' has shape {data['next_obs'].shape}, expected {obs.shape}")
    for k in ("rewards", "mask"):
        if data[k].shape != (n, t):
            raise FileFormatError(f"{path}: {k!r} has shape {data[k].shape}, expected ({n}, {t})")
    if act.ndim not in (2, 3) or act.shape[:2] != (n, t) or (act.ndim == 3 and act.shape[2] < 1):
        raise FileFormatError(f"{path}: 'actions' has shape {act.shape}, expected ({n}, {t}) or ({n}, {t}, A>=1)")
    expected = {
        "obs": np.floating,
        "next_obs": np.floating,
        "rewards": np.floating,
        "mask": np.bool_,
        "actions": np.integer if act.ndim == 2 else np.floating,
    }
    for k, kind in expected.items():
        if not np.issubdtype(data[k].dtype, kind):
            raise FileFormatError(f"{path}: {k!r} has dtype {data[k].dtype}, expected {kind.__name__}")
    for k in ("obs", "next_obs", "rewards", "actions"):
        if np.issubdtype(data[k].dtype, np.floating) and not np.all(np.isfinite(data[k])):
            raise FileFormatError(f"{path}: {k!r} contains NaN or inf")
    mask = data["mask"]
    if not mask[:, 0].all():
        raise FileFormatError(f"{path}: some trajectories are empty (mask[:, 0] is False)")
    if t > 1 and np.any(mask[:, 1:] & ~mask[:, :-1]):
        raise FileFormatError(f"{path}: 'mask' turns True again after an episode's end (expected True, then False)")
    _check_against_meta(path, obs, act, meta)
    if spec is not None:
        _check_against_spec(path, obs, act, spec)
    elif act.ndim == 2 and act.size and act.min() < 0:
        raise FileFormatError(f"{path}: 'actions' holds {int(act.min())}; discrete actions are >= 0")


def _check_against_meta(path: Path, obs: np.ndarray, act: np.ndarray, meta: dict) -> None:
    found = {"obs_dim": obs.shape[2], "discrete": act.ndim == 2, "action_dim": 0 if act.ndim == 2 else act.shape[2]}
    for k, v in found.items():
        if k in meta and meta[k] != v:
            raise FileFormatError(f"{path}: the arrays have {k} {v}, the metadata says {meta[k]!r}")


def _check_against_spec(path: Path, obs: np.ndarray, act: np.ndarray, spec) -> None:
    if obs.shape[2] != spec.obs_dim:
        raise FileFormatError(
            f"{path}: observations have size {obs.shape[2]}, env {spec.name!r} observes {spec.obs_dim} "
            f"('obs' has shape {obs.shape})"
        )
    if spec.discrete and act.ndim != 2:
        raise FileFormatError(
            f"{path}: 'actions' has shape {act.shape} ({act.dtype}): continuous, but env {spec.name!r} has "
            f"{spec.action_dim} discrete actions (expected integer actions of shape {act.shape[:2]})"
        )
    if not spec.discrete and (act.ndim != 3 or act.shape[2] != spec.action_dim):
        raise FileFormatError(
            f"{path}: 'actions' has shape {act.shape}, env {spec.name!r} takes continuous actions of size "
            f"{spec.action_dim} (expected {act.shape[:2] + (spec.action_dim,)})"
        )
    if spec.discrete and act.size:
        low, high = int(act.min()), int(act.max())
        if low < 0 or high >= spec.action_dim:
            bad = low if low < 0 else high
            raise FileFormatError(
                f"{path}: 'actions' holds action {bad}, env {spec.name!r} has actions 0..{spec.action_dim - 1}"
            )
