"""evil.contract: the results contract's rows, documents and errors (pure Python, no JAX)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from evil import contract

REPO = Path(__file__).resolve().parent.parent


def row(**changes) -> dict:
    base = dict(stage="online", env="gridworld", method="evil", variant="", seed=0, dynamics="train")
    base.update(normalized_return=0.5, cross_entropy=None, env_steps=10, wall_s=1.0, **{"return": 2.0})
    return {**base, **changes}


def test_importing_the_contract_pulls_in_no_jax_and_no_numpy():
    names = "('jax', 'numpy', 'pipeline', 'app')"
    code = f"import sys, evil.contract; print(sorted(m for m in {names} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == "[]"


def test_summary_row_keeps_the_writers_order_and_values():
    values = row()
    assert list(contract.summary_row(**values)) == list(values)
    assert contract.summary_row(**values) == values  # null stays null when writing
    assert set(contract.SUMMARY_KEYS) <= set(values)


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({"seed": "x"}, "summary row.seed should be an integer, found 'x'"),
        ({"seed": True}, "summary row.seed should be an integer, found True"),
        ({"dynamics": "eval"}, "summary row.dynamics is 'eval', expected one of train, val, test"),
        ({"wall_s": "1"}, "summary row.wall_s should be a number or null, found '1'"),
    ],
)
def test_summary_row_names_the_column(changes, reason):
    with pytest.raises(contract.ContractError) as info:
        contract.summary_row(**row(**changes))
    assert str(info.value) == reason


def test_summary_row_lacking_a_column_is_a_value_error():
    values = row()
    del values["return"]
    with pytest.raises(ValueError, match="lacks return"):
        contract.summary_row(**values)


def test_read_summary_names_the_file_and_the_place():
    doc = contract.summary_doc([row(), row(seed=1), row(seed=2), row(seed="x")])
    with pytest.raises(contract.ContractError) as info:
        contract.read_summary(doc, "results/summary.json")
    assert str(info.value) == "results/summary.json: rows[3].seed should be an integer, found 'x'"
    assert info.value.reason == "rows[3].seed should be an integer, found 'x'"


def test_read_summary_normalises_for_readers_only():
    doc = contract.summary_doc([row(variant=None, extra="kept")])
    (read,), recovery = contract.read_summary(doc, "f")
    assert read["variant"] == "" and math.isnan(read["cross_entropy"]) and read["extra"] == "kept" and recovery == []
    (written,), _ = contract.read_summary(doc, "f", reading=False)
    assert written is doc["rows"][0]
    with pytest.raises(contract.ContractError, match=r"f: rows\[0\].wall_s is inf, expected a finite number"):
        contract.read_summary(contract.summary_doc([row(wall_s=math.inf)]), "f")


def test_documents_and_claims():
    assert contract.summary_doc([], None, aggregates=[]) == {"schema": 1, "rows": [], "recovery": [], "aggregates": []}
    with pytest.raises(contract.ContractError, match='f: expected "schema": 1, found 2'):
        contract.read_summary({"schema": 2, "rows": []}, "f")
    claim = {"id": 3, "text": "t", "verdict": contract.NOT_RUN, "evidence": {"n": 1}}
    assert contract.read_claims(contract.claims_doc([claim]), "c") == [{**claim, "id": "3", "evidence": '{"n": 1}'}]
    with pytest.raises(contract.ContractError, match=r"c: claims\[0\].verdict is 'maybe', expected one of holds"):
        contract.read_claims(contract.claims_doc([{**claim, "verdict": "maybe"}]), "c")
