"""The dynamics-family stages' files (issue 19), read and checked as ``app.data`` reads the others.

``family/<env>/members.json`` (``dvc repro family@<env>``)
    ``{"env", "param" (the family's axis), "reference": "oracle" | "true_reward", "val": [member...],
    "test": [member...]}``; a member is ``{"member" (int), "seed" (int), "value" (number), "params": {...},
    "random_return", "reference_return" (numbers), ...}``; gridworld's ``params.walls`` is a list of equal-length
    strings, ``#`` a wall and ``.`` a free cell. Extra keys allowed.
``transfer_family/gridworld-<method>/paths.npz`` (``dvc repro transfer_family@gridworld-<method>``) and, for the
true-reward judge, ``family/gridworld/paths.npz`` (``dvc repro family@gridworld``)
    ``<family>_seed<s>_agent`` int[M, T, 2] ((row, col) per step, -1 rows after the episode ended) and
    ``<family>_seed<s>_goals`` int[M, 2, 2] (goal 1, goal 2); axis 0 follows members.json's order of that family.
The family rows of ``summary.json`` are read by ``app.data.load_family``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from app.array_files import _array, _npz
from app.data import MalformedResult, _parser, _read, _read_json, results_dir
from app.recovery_files import _number, _object
from evil.contract import FAMILIES

REFERENCES = ("oracle", "true_reward")
JUDGE = "true_reward"  # the method whose paths the family stage itself writes
PATH_KEY = re.compile(r"^(?P<family>[a-z]+)_seed(?P<seed>\d+)_(?P<kind>agent|goals)$")
# Shown when summary.json has no family rows: the stages that make them, then the report that gathers them.
REPRO_ROWS = "dvc repro family transfer_family report"


def members_file(env: str, root: Path | None = None) -> Path:
    return (root or results_dir()) / "family" / env / "members.json"


def members_command(env: str) -> str:
    return f"dvc repro family@{env}"


def paths_file(method: str, root: Path | None = None) -> Path:
    root = root or results_dir()
    if method == JUDGE:
        return root / "family" / "gridworld" / "paths.npz"
    return root / "transfer_family" / f"gridworld-{method}" / "paths.npz"


def paths_command(method: str) -> str:
    return members_command("gridworld") if method == JUDGE else f"dvc repro transfer_family@gridworld-{method}"


def _integer(file: Path, where: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise MalformedResult(file, f"{where} is {value!r}, expected an integer")
    return value


def _walls(file: Path, where: str, value) -> np.ndarray:
    """bool[H, W] from rows of '#' (wall) and '.' (free)."""
    if not isinstance(value, list) or not value or not all(isinstance(r, str) and r for r in value):
        raise MalformedResult(file, f"{where} should be a non-empty list of strings of '#' and '.'")
    if len({len(r) for r in value}) != 1 or set("".join(value)) - {"#", "."}:
        raise MalformedResult(file, f"{where} should be rows of equal length holding only '#' and '.'")
    return np.array([[c == "#" for c in r] for r in value], dtype=bool)


@_parser
def _parse_members(file: Path, env: str) -> dict:
    doc = _object(file, "the file", _read_json(file))
    if doc.get("env", env) != env:
        raise MalformedResult(file, f'"env" is {doc["env"]!r} but the file lies under family/{env}/')
    param, reference = doc.get("param"), doc.get("reference")
    if not isinstance(param, str) or not param:
        raise MalformedResult(file, f'"param" is {param!r}, expected the family\'s parameter name')
    if reference not in REFERENCES:
        raise MalformedResult(file, f'"reference" is {reference!r}, expected "oracle" or "true_reward"')
    rows, walls = [], {}
    for family in FAMILIES:
        members = doc.get(family)
        if not isinstance(members, list) or not members:
            raise MalformedResult(file, f'"{family}" should be a non-empty list of members')
        for i, entry in enumerate(members):
            where = f"{family}[{i}]"
            entry = _object(file, where, entry)
            member = _integer(file, f"{where}.member", entry.get("member"))
            row = {"family": family, "member": member, "position": i,
                   "seed": _integer(file, f"{where}.seed", entry.get("seed"))}  # fmt: skip
            for key in ("value", "random_return", "reference_return"):
                row[key] = _number(file, f"{where}.{key}", entry.get(key), nullable=False)
            params = _object(file, f"{where}.params", entry.get("params"))
            if env == "gridworld":
                walls[(family, member)] = _walls(file, f"{where}.params.walls", params.get("walls"))
            rows.append(row)
        ids = [r["member"] for r in rows if r["family"] == family]
        if len(set(ids)) != len(ids):
            raise MalformedResult(file, f'"{family}" lists a member id more than once')
    return {"env": env, "param": param, "reference": reference, "members": pd.DataFrame.from_records(rows),
            "walls": walls}  # fmt: skip


def load_members(env: str, root: Path | None = None) -> dict:
    """``members.json``: {"param", "reference", "members": DataFrame (family, member, position, seed, value,
    random_return, reference_return), "walls": {(family, member): bool[H, W]} (gridworld; else empty)}."""
    return _read(_parse_members, members_file(env, root), members_command(env), env)


@_parser
def _parse_paths(file: Path) -> dict[tuple[str, int], dict[str, np.ndarray]]:
    arrays = _npz(file)
    found = {(m["family"], int(m["seed"])) for m in map(PATH_KEY.match, arrays) if m and m["family"] in FAMILIES}
    if not found:
        raise MalformedResult(file, f"holds no <family>_seed<s>_agent arrays (has: {', '.join(sorted(arrays))})")
    paths = {}
    for family, seed in sorted(found):
        prefix = f"{family}_seed{seed}"
        agent = _array(file, arrays, f"{prefix}_agent", "i", 3, 2).astype(np.int64)
        goals = _array(file, arrays, f"{prefix}_goals", "i", 3, 2).astype(np.int64)
        if goals.shape[1:] != (2, 2) or goals.shape[0] != agent.shape[0]:
            raise MalformedResult(
                file, f"{prefix}_goals has shape {goals.shape}, expected ({agent.shape[0]}, 2, 2) like {prefix}_agent"
            )
        ended = (agent == -1).all(axis=-1)
        if ((agent < 0) & ~ended[..., None]).any() or (goals < 0).any():
            raise MalformedResult(file, f"{prefix} holds negative cells other than whole -1 rows after the end")
        # -1 pads only after the episode: a step recorded after a padded one means the arrays are scrambled.
        if (np.diff(ended.astype(np.int8), axis=1) < 0).any():
            raise MalformedResult(file, f"{prefix}_agent has a step after its -1 padding")
        paths[(family, seed)] = {"agent": agent, "goals": goals}
    return paths


def load_paths(method: str, members: dict, family: str, seed: int, root: Path | None = None) -> dict:
    """{"agent": int[M, T, 2], "goals": int[M, 2, 2]} of one (family, seed) of a method's ``paths.npz``,
    checked against ``members`` (``load_members("gridworld")``): one episode per member, cells on its grid."""
    file = paths_file(method, root)
    paths = _read(_parse_paths, file, paths_command(method))
    if (family, seed) not in paths:
        has = ", ".join(f"{f} seed {s}" for f, s in sorted(paths))
        raise MalformedResult(file, f"holds no {family} seed {seed} episodes (has: {has})")
    episodes = paths[(family, seed)]
    listed = members["members"][members["members"]["family"] == family]
    if len(episodes["agent"]) != len(listed):
        raise MalformedResult(
            file, f"{family}_seed{seed}_agent has {len(episodes['agent'])} members, members.json {len(listed)}"
        )
    height = min(w.shape[0] for w in members["walls"].values())
    width = min(w.shape[1] for w in members["walls"].values())
    cells = np.concatenate([episodes["agent"].reshape(-1, 2), episodes["goals"].reshape(-1, 2)])
    if (cells[:, 0] >= height).any() or (cells[:, 1] >= width).any():
        raise MalformedResult(file, f"{family}_seed{seed} holds cells outside the {height}x{width} grid")
    return episodes
