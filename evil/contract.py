"""The results contract: the names and row shapes of what the pipeline writes and the dashboard reads.

`results/summary.json` = {"schema": 1, "rows": [...], "recovery": [...], "family": [...]} (each stage's
`results/<stage>/<target>/summary_rows.json` has the same shape) and `results/claims.json` =
{"schema": 1, "claims": [...]}. A row's columns and their kinds are the tables below: adding a column is one entry
in `SUMMARY_COLUMNS`, `RECOVERY_COLUMNS`, `FAMILY_COLUMNS` or `CLAIM_COLUMNS`. Extra keys are allowed everywhere
(the contract only grows); renaming or dropping a column or a name means bumping `SCHEMA`.

Writers (`pipeline/`) check a row with `summary_row` / `check_record(..., reading=False)` and write it as they
built it; readers (`app/`, `pipeline/report.py`) get normalised copies from `read_summary` / `read_claims` (a null
variant reads as "", a null number as NaN). Errors are `ContractError`s that name the file and the place, e.g.
``results/summary.json: rows[3].seed should be an integer, found 'x'``.

Pure Python: no JAX, no NumPy, nothing from `pipeline/` or `app/`.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

SCHEMA = 1

# train: what demos come from; val: where every hyperparameter choice is made; test: reported only.
DYNAMICS = ("train", "val", "test")
STAGES = (
    "experts",
    "online",
    "transfer",
    "underspecified",
    "gravity",
    "family",
    "transfer_family",
    "offline",
    "ablate",
    "shaping",
)
ENVS = ("gridworld", "reacher", "pointmass", "cartpole")
ONLINE_ENVS = ("gridworld", "reacher")  # the envs of stages online@ and transfer@
# true_reward: fresh PPO agents trained on the environment's own reward by the same judge (a family's ceiling).
METHODS = ("evil", "bc", "airl", "expert", "random", "true_reward")
FAMILIES = ("val", "test")  # a dynamics family's two halves: choices are made on val, test is only reported
OFFLINE_VARIANTS = ("2a", "2b", "2c", "2d", "2e", "2f")
HOLDS, FAILS, NOT_RUN = "holds", "does not hold", "not run"
VERDICTS = (HOLDS, FAILS, NOT_RUN)


class ContractError(ValueError):
    """A document or row breaks the contract: `where` (e.g. ``rows[3].seed``) and what is wrong, in `file`."""

    def __init__(self, where: str, problem: str, file: str | Path | None = None):
        self.where, self.problem, self.file = where, problem, file
        super().__init__(f"{file}: {self.reason}" if file is not None else self.reason)

    @property
    def reason(self) -> str:
        """The message without the file: ``rows[3].seed should be an integer, found 'x'``."""
        return f"{self.where} {self.problem}" if self.where else self.problem

    def in_file(self, file: str | Path) -> ContractError:
        return ContractError(self.where, self.problem, file)

    def __reduce__(self):  # picklable with its three fields, so a stage worker's error reaches the stage intact
        return ContractError, (self.where, self.problem, self.file)


# ------------------------------------------------------------------------------------------- column kinds


@dataclass(frozen=True)
class Text:
    """A string; with `null_as`, null is allowed and reads as that string."""

    null_as: str | None = None

    def read(self, value, where: str, reading: bool):
        if value is None and self.null_as is not None:
            return self.null_as if reading else value
        if not isinstance(value, str):
            raise ContractError(where, f"should be a string, found {value!r}")
        return value


@dataclass(frozen=True)
class Integer:
    def read(self, value, where: str, reading: bool):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ContractError(where, f"should be an integer, found {value!r}")
        return value


@dataclass(frozen=True)
class Number:
    """A number, or null/NaN when not measured. A reader also refuses inf, which would poison every mean (a
    writer's inf is written as null, see `evil.io.save_json`)."""

    def read(self, value, where: str, reading: bool):
        if value is None:
            return math.nan if reading else value
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ContractError(where, f"should be a number or null, found {value!r}")
        if reading and math.isinf(value):
            raise ContractError(where, f"is {value}, expected a finite number")
        return float(value) if reading else value


@dataclass(frozen=True)
class OneOf:
    names: tuple[str, ...]

    def read(self, value, where: str, reading: bool):
        if value not in self.names:
            if len(self.names) == 2:
                expected = f"{self.names[0]!r} or {self.names[1]!r}"
            else:
                expected = f"one of {', '.join(self.names)}"
            raise ContractError(where, f"is {value!r}, expected {expected}")
        return value


@dataclass(frozen=True)
class Shown:
    """Any JSON value, read as display text: a string as it is, anything else as JSON (`as_json`) or `str`."""

    as_json: bool = False

    def read(self, value, where: str, reading: bool):
        if not reading or isinstance(value, str):
            return value
        return json.dumps(value) if self.as_json else str(value)


TEXT, INTEGER, NUMBER = Text(), Integer(), Number()

# ------------------------------------------------------------------------------------------------- rows

SUMMARY_COLUMNS = {
    "stage": TEXT,
    "env": TEXT,
    "method": TEXT,
    "variant": Text(null_as=""),
    "seed": INTEGER,
    "dynamics": OneOf(DYNAMICS),
    "normalized_return": NUMBER,
    "return": NUMBER,
    "cross_entropy": NUMBER,
    "env_steps": NUMBER,
    "wall_s": NUMBER,
}
RECOVERY_COLUMNS = {
    "stage": TEXT,
    "experiment": TEXT,
    "seed": INTEGER,
    "param": TEXT,
    "truth": NUMBER,
    "estimate": NUMBER,
    "abs_error": NUMBER,
    "rel_error": NUMBER,
}
# A family row: one method's judgement on one member of a seeded dynamics family (stages family, transfer_family).
# `param` names the family's dynamics axis (torque_scale, wall_density, gravity, ...) and `value` is the member's;
# the normalised return is against the member's own `reference_return` (its oracle where the env has one, else the
# true-reward judge) and `random_return` (a uniform random policy in that member).
FAMILY_COLUMNS = {
    "stage": TEXT,
    "env": TEXT,
    "method": TEXT,
    "family": OneOf(FAMILIES),
    "member": INTEGER,
    "seed": INTEGER,
    "param": TEXT,
    "value": NUMBER,
    "normalized_return": NUMBER,
    "return": NUMBER,
    "reference_return": NUMBER,
    "random_return": NUMBER,
}
CLAIM_COLUMNS = {"id": Shown(), "text": Shown(), "verdict": OneOf(VERDICTS), "evidence": Shown(as_json=True)}

SUMMARY_KEYS = tuple(SUMMARY_COLUMNS)
RECOVERY_KEYS = tuple(RECOVERY_COLUMNS)
FAMILY_KEYS = tuple(FAMILY_COLUMNS)
CLAIM_KEYS = tuple(CLAIM_COLUMNS)
GROUP_KEYS = ("stage", "env", "method", "variant", "dynamics")  # a summary row's identity, less the seed
METRIC_KEYS = tuple(k for k in SUMMARY_KEYS if isinstance(SUMMARY_COLUMNS[k], Number))


def check_record(item, columns: Mapping, where: str, *, reading: bool = True) -> dict:
    """`item` checked against `columns`: a reader's normalised copy (extra keys kept), or, with
    `reading=False`, the writer's own dict unchanged."""
    if not isinstance(item, dict):
        raise ContractError(where, f"should be an object, found {type(item).__name__}")
    missing = [k for k in columns if k not in item]
    if missing:
        raise ContractError(where, f"lacks {', '.join(missing)}")
    checked = {k: kind.read(item[k], f"{where}.{k}", reading) for k, kind in columns.items()}
    return {**item, **checked} if reading else item


def summary_row(**values) -> dict:
    """A writer's summary row, checked (a ContractError names the missing or mistyped column); key order kept."""
    return check_record(values, SUMMARY_COLUMNS, "summary row", reading=False)


# ------------------------------------------------------------------------------------------------ documents


def family_row(**values) -> dict:
    """A writer's family row, checked like `summary_row`."""
    return check_record(values, FAMILY_COLUMNS, "family row", reading=False)


def summary_doc(rows: list[dict], recovery: list[dict] | None = None, family: list[dict] | None = None, **extra):
    """The document a stage (or the report) writes: {"schema", "rows", "recovery", **extra}, and "family" when given
    (documents of stages without families stay as they were)."""
    doc = {"schema": SCHEMA, "rows": rows, "recovery": recovery or []}
    return {**doc, "family": family, **extra} if family is not None else {**doc, **extra}


def claims_doc(claims: list[dict]) -> dict:
    return {"schema": SCHEMA, "claims": claims}


def _items(doc, key: str, *, required: bool = True) -> list:
    if not isinstance(doc, dict):
        raise ContractError("", f"expected a JSON object, found {type(doc).__name__}")
    if doc.get("schema") != SCHEMA:
        raise ContractError("", f'expected "schema": {SCHEMA}, found {doc.get("schema")!r}')
    items = doc.get(key) if required else doc.get(key, [])
    if not isinstance(items, list):
        raise ContractError("", f'expected "{key}" to be a list, found {type(items).__name__}')
    return items


def _records(items: list, columns: Mapping, name: str, reading: bool) -> list[dict]:
    return [check_record(item, columns, f"{name}[{i}]", reading=reading) for i, item in enumerate(items)]


def read_summary(doc, file: str | Path, *, reading: bool = True) -> tuple[list[dict], list[dict]]:
    """(rows, recovery) of a summary document (`summary.json` or a stage's `summary_rows.json`), checked;
    `recovery` may be absent. Raises ContractError naming `file`."""
    try:
        rows = _records(_items(doc, "rows"), SUMMARY_COLUMNS, "rows", reading)
        recovery = _records(_items(doc, "recovery", required=False), RECOVERY_COLUMNS, "recovery", reading)
    except ContractError as exc:
        raise exc.in_file(file) from None
    return rows, recovery


def read_family(doc, file: str | Path, *, reading: bool = True) -> list[dict]:
    """The family rows of a summary document, checked; a document written before families existed has none."""
    try:
        return _records(_items(doc, "family", required=False), FAMILY_COLUMNS, "family", reading)
    except ContractError as exc:
        raise exc.in_file(file) from None


def read_claims(doc, file: str | Path, *, reading: bool = True) -> list[dict]:
    """The claims of `claims.json`, checked: id and text as text, evidence as text (other JSON values as JSON)."""
    try:
        return _records(_items(doc, "claims"), CLAIM_COLUMNS, "claims", reading)
    except ContractError as exc:
        raise exc.in_file(file) from None


# ------------------------------------------------------------------------------------------------ provenance

# The report stage's own dvc.lock entry is written after it runs, so it is left out of the digest.
LOCK_EXCLUDED_STAGES = ("report",)


def lock_digest(text: bytes) -> str:
    """sha256 of dvc.lock without the report stage's own entry (DVC writes it after the stage has run): what
    `results/provenance.json` records (`pipeline/report.py`) and what the dashboard compares it with.

    Cut from the text, not parsed: DVC writes each stage as a block under ``stages:`` that starts at an indent of
    two spaces, so the block runs from ``  report:`` to the next line indented two spaces or less."""
    kept, skipping = [], False
    for line in text.decode("utf-8", errors="surrogateescape").splitlines(keepends=True):
        body = line.rstrip("\r\n")
        indent = len(body) - len(body.lstrip(" "))
        if body.strip() and indent <= 2:
            skipping = indent == 2 and body.strip().removesuffix(":").strip("'\"") in LOCK_EXCLUDED_STAGES
        if not skipping:
            kept.append(line)
    return hashlib.sha256("".join(kept).encode("utf-8", errors="surrogateescape")).hexdigest()
