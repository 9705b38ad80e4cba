"""Stage `report`: merge every stage's summary rows into results/summary.json and judge the claims.

Reads results/<stage>/<target>/summary_rows.json (each stage writes its own) and writes the results contract:
results/summary.json = {"schema": 1, "rows": [...], "recovery": [...], "family": [...]} and
results/claims.json = {"schema": 1, "claims": [{"id", "text", "verdict", "evidence"}]} and
results/provenance.json = {"commit": git HEAD or null, "dirty": bool (null without git), "params_digest" (null
without params.yaml), "dvc_lock_digest" (null without dvc.lock), "date", "host"}: what the dashboard says the results
came from. "host" is the machine the report ran on (under `dvc repro`, the one the stages ran on): its CPU, the widest
vector instructions XLA can use there, jax/jaxlib and XLA_FLAGS. XLA compiles for the host CPU, so the same code and
seeds give other numbers on another CPU (measured: README, "Reproducibility"); the host says which one made these.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import sys
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from evil.contract import (
    GROUP_KEYS,
    METRIC_KEYS,
    ContractError,
    claims_doc,
    lock_digest,
    read_claims,
    read_family,
    read_summary,
    summary_doc,
)
from evil.io import FileFormatError, load_json, save_json
from pipeline.claims import Evidence, judge_all, mean_se
from pipeline.common import RESULTS


def collect(results: Path) -> tuple[list[dict], list[dict], list[dict]]:
    """(rows, recovery, family) of every stage's summary_rows.json, each checked as written."""
    rows, recovery, family = [], [], []
    for path in sorted(results.glob("*/*/summary_rows.json")):
        try:
            doc = load_json(path)
            part_rows, part_recovery = read_summary(doc, path, reading=False)
            part_family = read_family(doc, path, reading=False)
        except ContractError as exc:
            raise FileFormatError(str(exc)) from None
        rows.extend(part_rows)
        recovery.extend(part_recovery)
        family.extend(part_family)
    return rows, recovery, family


def aggregate(rows: list[dict]) -> list[dict]:
    """Mean and standard error over seeds per (stage, env, method, variant, dynamics) — an extension of the
    contract for readers that want the aggregate without recomputing it."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in GROUP_KEYS), []).append(r)
    out = []
    for key, members in groups.items():
        agg = dict(zip(GROUP_KEYS, key, strict=True), seeds=sorted({m["seed"] for m in members}))
        for metric in METRIC_KEYS:
            vals = np.array([np.nan if m.get(metric) is None else m[metric] for m in members], dtype=float)
            agg[metric], agg[f"{metric}_se"] = mean_se(vals)
        out.append(agg)
    return out


GIT_TIMEOUT_S = 10
# Changes under these do not make the code that made the results differ from the commit: outputs and the lock.
NOT_SOURCE = ("dvc.lock", "results/", "data/")


def _git(repo: Path, *args: str) -> str | None:
    """stdout of ``git -C repo <args>``, or None where git is absent, fails or hangs."""
    try:
        done = subprocess.run(
            ["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=GIT_TIMEOUT_S, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout if done.returncode == 0 else None


def dirty(repo: Path) -> bool | None:
    """Whether tracked files other than dvc.lock, results/ and data/ have uncommitted changes; None without git."""
    prefix = _git(repo, "rev-parse", "--show-prefix")
    status = _git(repo, "status", "--porcelain=v1", "-z", "--untracked-files=no", "--", ".")
    if prefix is None or status is None:
        return None
    fields = status.split("\0")
    paths, i = [], 0
    while i < len(fields):
        entry = fields[i]
        if len(entry) > 3:
            paths.append(entry[3:])
            if entry[0] in "RC":  # a rename or copy: its source path follows as its own field
                i += 1
                paths.append(fields[i] if i < len(fields) else "")
        i += 1
    prefix = prefix.strip()
    ignored = tuple(prefix + p for p in NOT_SOURCE)
    return any(not (p == ignored[0] or p.startswith(ignored[1:])) for p in paths if p)


# The widest x86 vector extensions XLA's CPU backend targets, widest first (/proc/cpuinfo flag -> name).
ISA_FLAGS = (("avx512f", "AVX512"), ("avx2", "AVX2"), ("avx", "AVX"), ("sse4_2", "SSE4_2"))


def host() -> dict:
    """The CPU and the numeric stack the results were computed with (what XLA compiles for)."""
    info = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():  # the first processor's entries
            key, _, value = line.partition(":")
            info.setdefault(key.strip(), value.strip())
    except OSError:  # not Linux: the processor string only
        pass
    cpu, flags = info.get("model name") or platform.processor() or None, set(info.get("flags", "").split())
    versions = {}
    for package in ("jax", "jaxlib"):
        try:
            versions[package] = version(package)
        except PackageNotFoundError:
            versions[package] = None
    return {
        "machine": platform.machine(),
        "cpu": cpu,
        "isa": next((name for flag, name in ISA_FLAGS if flag in flags), None),
        **versions,
        "xla_flags": os.environ.get("XLA_FLAGS"),
    }


def provenance(repo: Path) -> dict:
    """Which commit and inputs of ``repo`` the results come from, and when."""
    head = _git(repo, "rev-parse", "HEAD")
    commit = head.strip() if head else None
    lock, params = repo / "dvc.lock", repo / "params.yaml"
    return {
        "commit": commit,
        "dirty": dirty(repo) if commit else None,
        "params_digest": hashlib.sha256(params.read_bytes()).hexdigest() if params.is_file() else None,
        "dvc_lock_digest": lock_digest(lock.read_bytes()) if lock.is_file() else None,
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "host": host(),
    }


def run(results: Path = RESULTS) -> dict:
    rows, recovery, family = collect(results)
    # The project is the results folder's parent (where params.yaml lies); the dashboard looks there too.
    made_from = provenance(results.resolve().parent)
    # "family" only once a family stage has run: a summary without families stays as it was.
    summary = summary_doc(rows, recovery, family or None, aggregates=aggregate(rows))
    claims = judge_all(Evidence(rows, results, family))
    read_claims(claims_doc(claims), results / "claims.json", reading=False)  # a judge's verdict is one of VERDICTS
    # Both files once both exist: a failing claim judge leaves the old pair, never a new summary beside old claims.
    save_json(results / "summary.json", summary)
    save_json(results / "claims.json", claims_doc(claims))
    save_json(results / "provenance.json", made_from)
    for c in claims:
        print(f"[{c['verdict']}] {c['id']}: {c['evidence']}")
    return {"rows": rows, "claims": claims}


def main(argv=None):
    try:
        run()
    except FileFormatError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from exc


if __name__ == "__main__":
    main()
