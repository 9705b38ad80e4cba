"""Read and validate the files the pipeline writes under ``results/``; the dashboard reads nothing else.

The results directory is ``$EVIL_RESULTS`` (a relative value is taken from the repository root), default
``results``. Files read, and what is checked (extra keys are allowed everywhere; the contract only grows):

Dynamics: ``train`` (the demonstrations come from it), ``val`` (validation: where every hyperparameter choice is
made) and ``test`` (reported only). Every file below must hold ``train`` and ``test``; ``val`` is optional, so
results written before validation existed still read, but a file that has any ``val`` entry must hold all of them,
well formed (``{train,val,test}`` below: val optional).

``summary.json`` (``dvc repro``)
    ``{"schema": 1, "rows": [...], "recovery": [...]}``. A row per (stage, env, method, variant, seed,
    dynamics) with at least ``stage, env, method, variant`` (str; variant may be null), ``seed`` (int),
    ``dynamics`` ("train" | "val" | "test"), ``normalized_return, return, cross_entropy, env_steps, wall_s``
    (number, or null/NaN when not measured). A recovery row: ``stage, experiment, param`` (str), ``seed``
    (int), ``truth, estimate, abs_error, rel_error`` (number or null).
``claims.json`` (``dvc repro``)
    ``{"schema": 1, "claims": [{"id", "text", "verdict", "evidence"}]}`` with verdict one of "holds",
    "does not hold", "not run"; evidence is a string (any other JSON value is shown as JSON).
``experts/<env>/metrics.json`` (``dvc repro experts``), env in gridworld, reacher, pointmass, cartpole
    ``{"env": <env>, "train": {...}, "val": {...}, "test": {...}}`` ("val" optional); every numeric key of a
    dynamics' block is shown (``expert_return``, ``random_return``, optional ``oracle_return``, ...).
``experts/<env>/curve_train.csv``, ``curve_val.csv`` (optional), ``curve_test.csv`` (``dvc repro experts``)
    CSV with header ``update, env_steps, true_return`` (the PPO expert's training curve on each dynamics).
``experts/<env>/trajectories.npz`` (``dvc repro experts``), loaded with ``allow_pickle=False``
    gridworld: ``{train,val,test}_walls`` bool[H, W], ``{train,val,test}_agent`` int[N, T, 2] ((row, col) per
    step, -1 after the episode ends), ``{train,val,test}_goals`` int[N, G, 2].
    pointmass: ``{train,val,test}_xy`` float[N, T, 2] (NaN after the episode ends), ``{train,val,test}_goal``
    float[N, 2], ``{train,val,test}_obstacle`` float[3] (centre x, centre y, radius; radius <= 0: no obstacle).

``online/<env>-<method>/curves.csv`` (``dvc repro online@<env>-<method>``), env in gridworld, reacher,
method in evil, bc, airl
    CSV with at least ``seed, step, env_steps, cross_entropy, true_return``, one row per (seed, step): step is
    the generation (EvIL), epoch (BC) or iteration (AIRL). seed and step are integers; every other column is a
    number or empty/NaN (BC has no env steps and no return during training). EvIL adds diagnostics, each
    optional here: ``true_fitness`` (the cross-entropy the true reward reaches at the same inner-loop length),
    ``null_fitness`` (the same for the null reward R = 0), ``true_reward_return, k, fitness_min, fitness_max,
    l1_after, nonfinite_members`` (members whose fitness was not finite in that generation).
``online/gridworld-<method>/reward_maps_seed<s>.npz`` (``dvc repro online@gridworld-<method>``), method in
evil, airl
    ``goals`` int[2, 2] ((row, col) of goal 1 and goal 2), ``{train,val,test}_walls`` bool[H, W],
    ``{train,val,test}_stage{0,1}`` float[H, W] (learned r(s') of landing on each cell; stage 0: both goals present,
    stage 1: goal 1 found; NaN on walls), ``true_stage0, true_stage1`` float[H, W].
``online/reacher-<method>/reward_maps_seed<s>.npz`` (``dvc repro online@reacher-<method>``)
    ``x`` float[W], ``y`` float[H], ``goal`` float[2], ``learned, true`` float[H, W] (NaN outside the reachable
    disc).
``reward_maps_seed<s>.npz`` of either env, optionally: ``demo_learned, demo_true`` float[M] (finite), the
    recovered and the true reward at the M landing states of the train demonstrations' transitions (the Rewards
    page's Pearson r on demo states; absent: that column is empty).

``underspecified/{obstacle,no-obstacle}/`` and ``gravity/cartpole/`` (``dvc repro underspecified@obstacle`` ...)
    the environment-recovery stages' ``recovered.json``, ``trajectory.csv`` and (Point mass) ``arena.npz``: read
    and checked by ``app.recovery_files``, whose docstring gives their format.
``ablate/<setting>/``, ``ablate_signal/gridworld/`` and ``shaping/<target>/`` (``dvc repro ablate``, ``dvc repro
ablate_signal@gridworld``, ``dvc repro shaping``)
    the ablation and shaping stages' ``metrics.json`` and CSVs: read and checked by ``app.ablate_files``.
``provenance.json`` (``dvc repro report``)
    the commit, ``params.yaml`` digest and date the results came from: read by ``app.provenance`` (the sidebar).

Every loader caches on (path, mtime) and raises ``MissingResult`` (with the command that produces the file)
or ``MalformedResult`` (naming the file and what is wrong); a results folder that is a file or holds none of
the pipeline's files raises ``NotAResultsFolder`` (``folder_problem``); ``show_problems`` turns all into messages.
This module holds the JSON readers and the shared machinery; the CSV readers live in ``app.curve_files``, the
``.npz`` readers in ``app.array_files``, the summary tables in ``app.tables``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pandas as pd
import streamlit as st

from evil import contract

REPO_ROOT = Path(__file__).resolve().parent.parent
RESULTS_ENV_VAR = "EVIL_RESULTS"

REPRO_ALL = "dvc repro"
REPRO_EXPERTS = "dvc repro experts"
REPRO_ONLINE = "dvc repro online"

# The contract's names (`evil.contract`), in display order; names outside these lists sort after them.
SCHEMA, DYNAMICS, STAGES, ENVS, METHODS, VERDICTS = (
    contract.SCHEMA,
    contract.DYNAMICS,
    contract.STAGES,
    contract.ENVS,
    contract.METHODS,
    contract.VERDICTS,
)
# Every results file holds these; the others (validation) may be absent from results written before they existed.
REQUIRED_DYNAMICS = ("train", "test")
OPTIONAL_DYNAMICS = tuple(d for d in DYNAMICS if d not in REQUIRED_DYNAMICS)
DYNAMICS_TITLES = {"train": "train", "val": "validation", "test": "test"}
DYNAMICS_ROLES = {
    "train": "the demonstrations come from here",
    "val": "every hyperparameter choice is made here",
    "test": "reported only, never used to choose",
}
DYNAMICS_NOTE = (
    "Dynamics: train, where the demonstrations come from; validation (`val`), where every hyperparameter choice "
    "is made; test, reported only."
)
METHOD_TITLES = {"evil": "EvIL", "bc": "BC", "airl": "AIRL", "expert": "expert", "random": "random"}
ONLINE_ENVS = contract.ONLINE_ENVS
ONLINE_METHODS = ("evil", "bc", "airl")
REWARD_METHODS = ("evil", "airl")  # BC recovers no reward
REFERENCE_METHODS = ("expert", "random")
ENV_TITLES = {
    "gridworld": "Gridworld",
    "reacher": "Reacher",
    "pointmass": "Point mass",
    "cartpole": "CartPole",
}

GROUP_KEYS = list(contract.GROUP_KEYS)
TABLE_METRICS = ("normalized_return", "return", "cross_entropy", "env_steps")
CURVE_COLUMNS = ("update", "env_steps", "true_return")
TRAINING_COLUMNS = ("seed", "step", "env_steps", "cross_entropy", "true_return")
EVIL_DIAGNOSTICS = (
    "true_fitness",
    "null_fitness",
    "true_reward_return",
    "k",
    "fitness_min",
    "fitness_max",
    "l1_after",
    "nonfinite_members",
    "heldout_cross_entropy",
    "true_heldout_ce",
    "null_heldout_ce",
)


class ResultsProblem(Exception):
    """A results file the dashboard needs is missing or unreadable."""

    def __init__(self, path: Path, message: str):
        super().__init__(message)
        self.path = path
        self.message = message


class MissingResult(ResultsProblem):
    def __init__(self, path: Path, command: str):
        super().__init__(path, f"`{path}` is missing. Produce it with `{command}`.")
        self.command = command


class MalformedResult(ResultsProblem):
    def __init__(self, path: Path, reason: str):
        super().__init__(path, f"Cannot read `{path}`: {reason}")


@contextmanager
def show_problems() -> Iterator[None]:
    """Run a page section: a missing input becomes an info box, a malformed one an error (no traceback)."""
    try:
        yield
    except MissingResult as exc:
        st.info(exc.message, icon=":material/hourglass_empty:")
    except (MalformedResult, NotAResultsFolder) as exc:
        st.error(exc.message, icon=":material/error:")


def results_dir() -> Path:
    path = Path(os.environ.get(RESULTS_ENV_VAR) or "results").expanduser()
    return path if path.is_absolute() else REPO_ROOT / path


def experts_dir(root: Path | None = None) -> Path:
    return (root or results_dir()) / "experts"


def online_dir(root: Path | None = None) -> Path:
    return (root or results_dir()) / "online"


def repro_online(env: str, method: str) -> str:
    return f"{REPRO_ONLINE}@{env}-{method}"


def dynamics_title(dynamics: str) -> str:
    """'validation' for val; other names as they are."""
    return DYNAMICS_TITLES.get(dynamics, dynamics)


def _present_dynamics(has: Callable[[str], bool]) -> tuple[str, ...]:
    """The dynamics a file is read for, in contract order: the required ones, and each optional one it has
    (``has(dynamics)``); what is read is then checked as strictly as a required dynamics."""
    return tuple(d for d in DYNAMICS if d in REQUIRED_DYNAMICS or has(d))


RESULTS_MARKERS = ("summary.json", "claims.json", "experts", "online", "transfer", "underspecified", "gravity")


class NotAResultsFolder(ResultsProblem):
    """``$EVIL_RESULTS`` is a file, or a folder that holds nothing the pipeline writes."""


def folder_problem(root: Path | None = None) -> NotAResultsFolder | None:
    """Why ``root`` (default: the results directory) cannot be a results folder, or None.

    A missing or empty folder is not a problem here: it is results not produced yet (each page says what to run).
    """
    root = root or results_dir()
    hint = f"Point `{RESULTS_ENV_VAR}` at the folder `{REPRO_ALL}` writes (default `results/`)."
    try:
        if root.exists() and not root.is_dir():
            return NotAResultsFolder(root, f"`{root}` is a file, not a results folder. {hint}")
        if root.is_dir() and not any((root / name).exists() for name in RESULTS_MARKERS) and any(root.iterdir()):
            found = ", ".join(sorted(p.name for p in root.iterdir())[:5])
            markers = ", ".join(RESULTS_MARKERS)
            return NotAResultsFolder(
                root, f"`{root}` is not a results folder: it holds none of {markers} (found: {found}). {hint}"
            )
    except OSError as exc:
        return NotAResultsFolder(root, f"`{root}` cannot be read ({exc}). {hint}")
    return None


def _mtime_ns(path: Path, command: str) -> int:
    try:
        return path.stat().st_mtime_ns
    except (FileNotFoundError, NotADirectoryError):
        problem = folder_problem()
        if problem is not None:
            raise problem from None
        raise MissingResult(path, command) from None
    except OSError as exc:
        raise MalformedResult(path, f"cannot be read ({exc})") from None


# Every loader is a parser `parse(file: Path, *args)` read through `_read`, which caches on (parser, path, mtime,
# args): a rewritten file has a new mtime, so it is re-read without a restart. 128 entries per parser.
# Parsers are named by module and name: two modules' `_parse_curves` must never share a cache entry or a slot.
_PARSERS: dict[str, Callable] = {}


def _parser_name(parse: Callable) -> str:
    return f"{parse.__module__}.{parse.__qualname__}"


def _parser(parse: Callable) -> Callable:
    _PARSERS[_parser_name(parse)] = parse  # a reloaded module replaces its own parsers
    return parse


@st.cache_data(max_entries=128 * 8, show_spinner=False)
def _cached(parser: str, path: str, mtime_ns: int, *args):
    return _PARSERS[parser](Path(path), *args)


def _read(parse: Callable, path: Path, command: str, *args):
    """``parse(path, *args)``, cached; a missing file raises ``MissingResult`` naming ``command``."""
    return _cached(_parser_name(parse), str(path), _mtime_ns(path, command), *args)


def order_key(values: pd.Series, order: tuple[str, ...]) -> pd.Series:
    """Sort key putting known names in contract order, then the rest alphabetically."""
    rank = {name: i for i, name in enumerate(order)}
    return values.map(lambda v: (rank.get(v, len(order)), str(v)))


def sorted_names(values: pd.Series, order: tuple[str, ...]) -> list[str]:
    unique = pd.Series(values.unique())
    return [unique[i] for i in order_key(unique, order).sort_values().index]


# ---------------------------------------------------------------------------------------------------- JSON


def _read_json(path: Path) -> object:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise MalformedResult(path, str(exc)) from None
    except json.JSONDecodeError as exc:
        raise MalformedResult(path, f"not valid JSON ({exc})") from None


def _frame(records: list[dict], columns: dict) -> pd.DataFrame:
    return pd.DataFrame.from_records(records) if records else pd.DataFrame(columns=list(columns))


@_parser
def _parse_summary(file: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    try:
        rows, recovery = contract.read_summary(_read_json(file), file)
    except contract.ContractError as exc:
        raise MalformedResult(file, exc.reason) from None
    return _frame(rows, contract.SUMMARY_COLUMNS), _frame(recovery, contract.RECOVERY_COLUMNS)


def load_summary(root: Path | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(rows, recovery) of ``summary.json`` as DataFrames."""
    return _read(_parse_summary, (root or results_dir()) / "summary.json", REPRO_ALL)


@_parser
def _parse_family(file: Path) -> pd.DataFrame:
    try:
        rows = contract.read_family(_read_json(file), file)
    except contract.ContractError as exc:
        raise MalformedResult(file, exc.reason) from None
    return _frame(rows, contract.FAMILY_COLUMNS)


def load_family(root: Path | None = None) -> pd.DataFrame:
    """The dynamics-family rows of ``summary.json`` (``evil.contract.FAMILY_COLUMNS``); empty when the file was
    written before the family stages existed."""
    return _read(_parse_family, (root or results_dir()) / "summary.json", REPRO_ALL)


@_parser
def _parse_claims(file: Path) -> list[dict]:
    try:
        claims = contract.read_claims(_read_json(file), file)
    except contract.ContractError as exc:
        raise MalformedResult(file, exc.reason) from None
    return [{key: claim[key] for key in contract.CLAIM_KEYS} for claim in claims]


def load_claims(root: Path | None = None) -> list[dict]:
    return _read(_parse_claims, (root or results_dir()) / "claims.json", REPRO_ALL)


@_parser
def _parse_expert_metrics(file: Path, env: str) -> pd.DataFrame:
    doc = _read_json(file)
    if not isinstance(doc, dict):
        raise MalformedResult(file, f"expected a JSON object, found {type(doc).__name__}")
    if doc.get("env", env) != env:
        raise MalformedResult(file, f'"env" is {doc["env"]!r} but the file lies under experts/{env}/')
    records = []
    for dynamics in _present_dynamics(lambda d: d in doc):
        block = doc.get(dynamics)
        if not isinstance(block, dict):
            raise MalformedResult(file, f'expected "{dynamics}" to be an object, found {type(block).__name__}')
        # Show whatever numbers are there; strings/lists are metadata, not metrics.
        numbers = {k: float(v) for k, v in block.items() if isinstance(v, int | float) and not isinstance(v, bool)}
        records.append({"env": env, "dynamics": dynamics, **numbers})
    return pd.DataFrame.from_records(records)


def load_expert_metrics(env: str, root: Path | None = None) -> pd.DataFrame:
    """One row per dynamics (train, val if present, test) with every numeric key of ``experts/<env>/metrics.json``."""
    return _read(_parse_expert_metrics, experts_dir(root) / env / "metrics.json", REPRO_EXPERTS, env)
