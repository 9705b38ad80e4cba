"""Stage `report`: merge every stage's summary rows into results/summary.json and judge the claims.

Reads results/<stage>/<target>/summary_rows.json (each stage writes its own) and writes the results contract:
results/summary.json = {"schema": 1, "rows": [...], "recovery": [...]} and
results/claims.json = {"schema": 1, "claims": [{"id", "text", "verdict", "evidence"}]}.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from evil.contract import GROUP_KEYS, METRIC_KEYS, ContractError, claims_doc, read_claims, read_summary, summary_doc
from evil.io import FileFormatError, load_json, save_json
from pipeline.claims import Evidence, judge_all, mean_se
from pipeline.common import RESULTS


def collect(results: Path) -> tuple[list[dict], list[dict]]:
    rows, recovery = [], []
    for path in sorted(results.glob("*/*/summary_rows.json")):
        try:
            part_rows, part_recovery = read_summary(load_json(path), path, reading=False)  # checked, as written
        except ContractError as exc:
            raise FileFormatError(str(exc)) from None
        rows.extend(part_rows)
        recovery.extend(part_recovery)
    return rows, recovery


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


def run(results: Path = RESULTS) -> dict:
    rows, recovery = collect(results)
    summary = summary_doc(rows, recovery, aggregates=aggregate(rows))
    claims = judge_all(Evidence(rows, results))
    read_claims(claims_doc(claims), results / "claims.json", reading=False)  # a judge's verdict is one of VERDICTS
    # Both files once both exist: a failing claim judge leaves the old pair, never a new summary beside old claims.
    save_json(results / "summary.json", summary)
    save_json(results / "claims.json", claims_doc(claims))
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
