"""The ``dvc exp`` experiments of a repository, for the Sweeps page: their params, their DVC metrics and the
per-seed result rows each one committed.

The repository is ``$EVIL_REPO`` (default: the checkout the dashboard runs from). Experiments are listed through
DVC's Python API (``Repo.experiments.show``: the baselines of the last ``num`` commits and every experiment, queued,
running, failed or done, of each). Every file under ``results/`` is git-tracked (``cache: false`` in
``dvc.yaml``), so an experiment's commit holds its results: its per-seed rows are read from that commit with git,
the way the report stage reads them (every ``results/<stage>/<target>/summary_rows.json``; ``results/summary.json``
when a commit has none), so a sweep run with ``dvc exp run --queue -S ...`` is comparable as soon as it finishes.
"""

from __future__ import annotations

import json
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

import pandas as pd
import streamlit as st

from app.data import REPO_ROOT
from evil import contract

REPO_ENV_VAR = "EVIL_REPO"
PARAMS_FILE = "params.yaml"
SEED_PARAMS = ("seeds", "seed")  # swept over for error bars, never a series of their own
HOW_TO_SWEEP = (
    "Make some with `dvc exp run -S 'evil.gridworld.sigma=0.03'` (one experiment, run now) or queue a sweep, "
    "`dvc exp run --queue -S 'evil.gridworld.sigma=0.01,0.03,0.1' -S 'seeds=[0],[1],[2]'`, and run it with "
    "`dvc queue start -j 2`; each appears here when it finishes."
)


class SweepsProblem(Exception):
    """The repository's experiments cannot be listed (not a git or DVC repository, DVC failed)."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


@dataclass(frozen=True)
class Run:
    """A baseline commit or one of its experiments."""

    name: str
    rev: str  # full commit sha (a queued experiment's is its stash entry)
    baseline: str  # the baseline commit's sha
    kind: str  # "baseline" | "experiment"
    state: str  # "done" | "queued" | "running" | "failed"
    created: str | None
    params: dict = field(default_factory=dict)  # flattened: "evil.gridworld.sigma" (other files: "file:key")
    metrics: dict = field(default_factory=dict)  # flattened: "experts/cartpole:train.expert_return"
    error: str | None = None

    @property
    def label(self) -> str:
        return self.name if self.kind == "experiment" else f"{self.name} (baseline)"


def repo_dir() -> Path:
    path = Path(os.environ.get(REPO_ENV_VAR) or REPO_ROOT).expanduser()
    return path if path.is_absolute() else REPO_ROOT / path


def _git(root: Path, *args: str, stdin: bytes | None = None) -> bytes:
    out = subprocess.run(["git", "-C", str(root), *args], input=stdin, capture_output=True, timeout=60)
    if out.returncode != 0:
        raise SweepsProblem(f"`git {' '.join(args)}` failed in `{root}`: {out.stderr.decode(errors='replace')[-300:]}")
    return out.stdout


def fingerprint(root: Path) -> str:
    """Changes when a commit or an experiment (queued, run, removed) is added: HEAD and every ref under refs/exps."""
    if not root.is_dir():
        raise SweepsProblem(f"`{root}` is not a folder. Point `{REPO_ENV_VAR}` at a git + DVC repository.")
    if not (root / ".dvc").is_dir():
        raise SweepsProblem(
            f"`{root}` is not a DVC repository (no `.dvc/`), so it has no `dvc exp` experiments. "
            f"Point `{REPO_ENV_VAR}` at the repository (`git clone` + `dvc init`)."
        )
    try:
        head = _git(root, "rev-parse", "--verify", "-q", "HEAD").decode().strip()
    except SweepsProblem:
        raise SweepsProblem(
            f"`{root}` is not a git repository with a commit, and `dvc exp` keeps experiments as git commits. "
            f"Point `{REPO_ENV_VAR}` at a clone of the repository."
        ) from None
    refs = _git(root, "for-each-ref", "--format=%(objectname) %(refname)", "refs/exps").decode()
    return head + "\n" + refs


def _flatten(tree, prefix: str = "") -> dict:
    """{"a": {"b": 1}} -> {"a.b": 1}; lists stay values (a param like seeds is one value)."""
    if not isinstance(tree, dict):
        return {prefix: tree}
    flat = {}
    for key, value in tree.items():
        flat.update(_flatten(value, f"{prefix}.{key}" if prefix else str(key)))
    return flat


def metric_file_label(path: str) -> str:
    """results/experts/cartpole/metrics.json -> experts/cartpole."""
    path = str(PurePosixPath(path))
    path = path.removeprefix("results/")
    return path.removesuffix("/metrics.json").removesuffix(".json")


def _file_data(files: dict | None, numbers_only: bool, label) -> dict:
    flat = {}
    for path, content in (files or {}).items():
        data = content.get("data") if isinstance(content, dict) else None
        if not isinstance(data, dict):
            continue
        for key, value in _flatten(data).items():
            if numbers_only and (isinstance(value, bool) or not isinstance(value, int | float)):
                continue
            flat[label(path, key)] = value
    return flat


def _run(state, baseline: str, name: str, kind: str, status: str) -> Run:
    data = state.data
    created = data.timestamp.strftime("%Y-%m-%d %H:%M") if data is not None and data.timestamp else None
    params = _file_data(data and data.params, False, lambda p, k: k if p == PARAMS_FILE else f"{p}:{k}")
    metrics = _file_data(data and data.metrics, True, lambda p, k: f"{metric_file_label(p)}:{k}")
    error = getattr(state.error, "msg", None) or (str(state.error) if state.error else None)
    return Run(name, state.rev, baseline, kind, status, created, params, metrics, error)


def _show(root: Path, num: int) -> list[Run]:
    # Imported here: dvc takes about a second to import, and only this page needs it.
    from dvc.exceptions import DvcException
    from dvc.repo import Repo

    try:
        with Repo(str(root)) as repo:
            states = repo.experiments.show(num=num, hide_workspace=True)
    except DvcException as exc:
        raise SweepsProblem(f"DVC cannot list the experiments of `{root}`: {exc}") from None
    runs = []
    for base in states:
        runs.append(_run(base, base.rev, base.name or base.rev[:7], "baseline", "done"))
        for exp_range in base.experiments or []:
            executor = exp_range.executor
            status = executor.state if executor is not None and executor.state != "success" else "done"
            for state in exp_range.revs:
                runs.append(_run(state, base.rev, state.name or exp_range.name or state.rev[:7], "experiment", status))
    return runs


@st.cache_data(max_entries=16, ttl=60, show_spinner="Listing the dvc experiments ...")
def _cached_show(root: str, num: int, key: str) -> list[Run]:
    return _show(Path(root), num)


def list_runs(root: Path | None = None, num: int = 1) -> list[Run]:
    """Baselines of the last ``num`` commits and their experiments; cached until a commit or experiment is added
    (at most a minute, so a running experiment's state refreshes)."""
    root = root or repo_dir()
    return _cached_show(str(root), num, fingerprint(root))


# ---------------------------------------------------------------------------------------------- result rows


def _rows_paths(root: Path, rev: str) -> list[str]:
    names = _git(root, "ls-tree", "-r", "--name-only", rev, "--", "results").decode().splitlines()
    stage_files = sorted(n for n in names if len(PurePosixPath(n).parts) == 4 and n.endswith("/summary_rows.json"))
    return stage_files or [n for n in names if n == "results/summary.json"]


def _read_blobs(root: Path, rev: str, paths: list[str]) -> list[bytes]:
    """The files at ``rev``, with one git process (``cat-file --batch``)."""
    if not paths:
        return []
    out = _git(root, "cat-file", "--batch", stdin="".join(f"{rev}:{p}\n" for p in paths).encode())
    blobs, pos = [], 0
    for path in paths:
        end = out.index(b"\n", pos)
        header = out[pos:end].split()
        if len(header) < 3 or header[1] != b"blob":
            raise SweepsProblem(f"`{rev[:7]}:{path}` cannot be read from git")
        size = int(header[2])
        blobs.append(out[end + 1 : end + 1 + size])
        pos = end + 1 + size + 1
    return blobs


@st.cache_data(max_entries=512, show_spinner=False)
def _cached_rows(root: str, rev: str) -> tuple[pd.DataFrame, str | None]:
    # A commit never changes, so its rows are cached on its sha alone.
    root_path = Path(root)
    paths = _rows_paths(root_path, rev)
    rows, problems = [], []
    for path, blob in zip(paths, _read_blobs(root_path, rev, paths), strict=True):
        where = f"{rev[:7]}:{path}"
        try:
            part, _ = contract.read_summary(json.loads(blob), where)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            problems.append(f"`{where}` is not valid JSON ({exc})")
            continue
        except contract.ContractError as exc:
            problems.append(f"`{where}`: {exc.reason}")
            continue
        rows.extend(part)
    frame = pd.DataFrame.from_records(rows) if rows else pd.DataFrame(columns=list(contract.SUMMARY_COLUMNS))
    return frame, "; ".join(problems) or None


def run_rows(run: Run, root: Path | None = None) -> tuple[pd.DataFrame, str | None]:
    """(the per-seed summary rows the run's commit holds, a message about unreadable files or None)."""
    if run.state != "done":
        return pd.DataFrame(columns=list(contract.SUMMARY_COLUMNS)), None
    return _cached_rows(str(root or repo_dir()), run.rev)


# ------------------------------------------------------------------------------------------------- tables


def param_text(value) -> str:
    return json.dumps(value) if isinstance(value, list | dict) else str(value)


def changed_params(runs: list[Run]) -> list[str]:
    """Params whose value is not the same in every run (a missing param counts as a value), in params order."""
    keys = list(dict.fromkeys(k for run in runs for k in run.params))
    return [k for k in keys if len({param_text(run.params.get(k)) for run in runs}) > 1]


def changed_metrics(runs: list[Run]) -> list[str]:
    keys = list(dict.fromkeys(k for run in runs for k in run.metrics))
    return [k for k in keys if len({repr(run.metrics.get(k)) for run in runs}) > 1]


def runs_table(runs: list[Run], params: list[str], metrics: list[str]) -> pd.DataFrame:
    records = []
    for run in runs:
        record = {"experiment": run.label, "state": run.state, "created": run.created, "rev": run.rev[:7]}
        record.update({f"param {k}": param_text(run.params[k]) if k in run.params else None for k in params})
        record.update({k: run.metrics.get(k) for k in metrics})
        records.append(record)
    return pd.DataFrame.from_records(records)


def clear_cache() -> None:
    """Forget the listed experiments (not the results pages' caches, nor the rows of commits, which never change)."""
    _cached_show.clear()
