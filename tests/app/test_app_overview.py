"""The Overview's comparison matrix, bar charts, references and claims, checked against summary.json and
claims.json; and every page on results folders that are not results folders or hold truncated files."""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from streamlit.testing.v1 import AppTest
from test_app_pages import CURVES, EXPERTS, OVERVIEW, PAGE_FILES, REWARDS, charts, messages, plotly_array

DYN_TITLES = {"train": "train", "val": "validation", "test": "test"}
MAIN = {"evil": "EvIL", "bc": "BC", "airl": "AIRL"}


def _rows(results: Path) -> list[dict]:
    return json.loads((results / "summary.json").read_text())["rows"]


def _stats(rows: list[dict], metric: str, **key) -> tuple[float, float, int]:
    values = [r[metric] for r in rows if all(r[k] == v for k, v in key.items())]
    assert values, key
    return statistics.mean(values), statistics.stdev(values) / math.sqrt(len(values)), len(values)


def _text(mean: float, se: float, n: int) -> str:
    return f"{mean:.4g} ± {se:.2g} (n={n})"


def matrices(at: AppTest) -> dict[str, pd.DataFrame]:
    """The two comparison matrices, by metric: the env × dynamics tables that are not the references."""
    found = [
        d.value
        for d in at.table
        if {"env", "dynamics"} <= set(d.value.columns) and not {"stage", "expert: return"} & set(d.value.columns)
    ]
    assert len(found) == 2, [list(d.value.columns) for d in at.table]
    return dict(zip(("normalized_return", "cross_entropy"), found, strict=True))


def _cell(matrix: pd.DataFrame, env: str, dynamics: str, column: str) -> str:
    row = matrix[(matrix["env"] == env) & (matrix["dynamics"] == DYN_TITLES[dynamics])]
    assert len(row) == 1, (env, dynamics)
    return row.iloc[0][column]


@pytest.mark.parametrize("metric", ["normalized_return", "cross_entropy"])
def test_matrix_cells_match_summary(open_app, complete_results, metric):
    rows = _rows(complete_results)
    matrix = matrices(open_app(complete_results, OVERVIEW))[metric]
    # Main stages: train from the online stage, validation and test from the transfer stage.
    for env in ("gridworld", "reacher"):
        for dynamics, stage in (("train", "online"), ("val", "transfer"), ("test", "transfer")):
            for method, column in MAIN.items():
                expected = _text(*_stats(rows, metric, stage=stage, env=env, method=method, dynamics=dynamics))
                assert _cell(matrix, env, dynamics, column).removeprefix("★ ") == expected, (env, dynamics, method)
    # Every other stage and variant present in summary.json gets its own column, found without configuration.
    for stage, env, variant, column in (
        ("offline", "cartpole", "2a", "EvIL · offline 2a"),
        ("offline", "cartpole", "2c", "EvIL · offline 2c"),
        ("ablate", "gridworld", "no-l1", "EvIL · ablate no-l1"),
        ("gravity", "cartpole", "", "EvIL · gravity"),
    ):
        expected = _text(*_stats(rows, metric, stage=stage, env=env, method="evil", variant=variant, dynamics="test"))
        assert _cell(matrix, env, "test", column).removeprefix("★ ") == expected
    # References are not columns of the comparison.
    assert not {"expert", "random"} & set(matrix.columns)
    # Point mass has a transfer-stage EvIL only: BC and AIRL are blank there, not zero.
    assert _cell(matrix, "pointmass", "test", "BC") == ""


def test_matrix_marks_the_best_of_each_row(open_app, complete_results):
    found = matrices(open_app(complete_results, OVERVIEW))
    for metric, matrix in found.items():
        for _, row in matrix.iterrows():
            cells = {c: v for c, v in row.items() if c not in ("env", "dynamics") and v}
            means = {c: float(v.removeprefix("★ ").split(" ")[0]) for c, v in cells.items()}
            starred = [c for c, v in cells.items() if v.startswith("★ ")]
            if len(means) < 2:
                assert not starred
                continue
            best = max(means.values()) if metric == "normalized_return" else min(means.values())
            assert len(starred) == 1 and means[starred[0]] == best, (metric, row.to_dict())


def test_bar_charts_hold_means_and_standard_errors(open_app, complete_results):
    rows = _rows(complete_results)
    figures = {fig["layout"]["title"]["text"]: fig for fig in charts(open_app(complete_results, OVERVIEW))}
    fig = figures["normalised return, ± standard error"]
    # The first panel is gridworld; its BC bars are the online (train) and transfer (val, test) means.
    (bc,) = [t for t in fig["data"] if t["name"] == "BC" and t.get("xaxis", "x") == "x"]
    assert list(bc["x"]) == ["train", "validation", "test"]
    expected = [
        _stats(rows, "normalized_return", stage=s, env="gridworld", method="bc", dynamics=d)
        for d, s in (("train", "online"), ("val", "transfer"), ("test", "transfer"))
    ]
    np.testing.assert_allclose(plotly_array(bc["y"]), [m for m, _, _ in expected])
    np.testing.assert_allclose(plotly_array(bc["error_y"]["array"]), [se for _, se, _ in expected])
    assert "cross-entropy (nats), ± standard error" in figures


def test_references_have_their_own_table(open_app, complete_results):
    rows = _rows(complete_results)
    at = open_app(complete_results, OVERVIEW)
    (refs,) = [d.value for d in at.table if "expert: return" in d.value.columns]
    row = refs[(refs["env"] == "reacher") & (refs["dynamics"] == "test")].iloc[0]
    assert row["expert: return"] == _text(*_stats(rows, "return", stage="experts", env="reacher", method="expert",
                                                  dynamics="test"))  # fmt: skip
    assert row["random: cross-entropy (nats)"] == "—"  # the random policy has no cross-entropy (null)


def test_caption_counts_what_the_stage_filter_shows(open_app, complete_results):
    rows = _rows(complete_results)
    at = open_app(complete_results, OVERVIEW)
    at.multiselect(key="overview-stages").set_value(["offline"]).run()
    offline = [r for r in rows if r["stage"] == "offline"]
    hours = sum(r["wall_s"] for r in offline) / 3600
    caption = next(c for c in messages(at, "caption") if c.startswith("Shown:"))
    assert caption.startswith(f"Shown: {len(offline)} of {len(rows)} runs (1 of ")
    assert f"{hours:.2f} h" in caption and "3 seeds (0, 1, 2)" in caption
    assert set(matrices(at)["normalized_return"]["env"]) == {"cartpole"}


def test_claims_filter_by_verdict_and_point_to_their_chart(open_app, complete_results):
    claims = json.loads((complete_results / "claims.json").read_text())
    claims["claims"] += [
        {"id": "online-gridworld-test-return", "text": "R", "verdict": "holds", "evidence": "e"},
        {"id": "online-reacher-test-ce", "text": "CE", "verdict": "does not hold", "evidence": "e"},
        {"id": "experts-reacher", "text": "X", "verdict": "holds", "evidence": "e"},
        {"id": "online-reacher-fitness-signal", "text": "F", "verdict": "does not hold", "evidence": "e"},
    ]
    (complete_results / "claims.json").write_text(json.dumps(claims))
    at = open_app(complete_results, OVERVIEW)
    text = "\n".join(messages(at, "markdown"))
    assert "[Overview › normalised return (Gridworld, test dynamics)](#normalised-return)" in text
    assert "[Overview › cross-entropy (Reacher, test dynamics)](#cross-entropy)" in text
    assert "(experts)" in text and "Training curves › Reacher › EvIL diagnostics](curves)" in text
    at.multiselect(key="overview-verdicts").set_value(["does not hold"]).run()
    shown = [t for t in messages(at, "markdown") if "** — " in t]
    assert len(shown) == 3 and all("does not hold" in t for t in shown), shown


# ------------------------------------------------------------------------------------------- Bad folders


@pytest.mark.parametrize("page", PAGE_FILES)
def test_results_pointing_at_a_file(open_app, tmp_path, page):
    file = tmp_path / "summary.json"
    file.write_text("{}")
    at = open_app(file, page)
    assert not at.exception, [e.value for e in at.exception]
    errors = messages(at, "error")
    assert len(errors) == 1 and f"`{file}` is a file, not a results folder" in errors[0], errors
    assert not at.info


@pytest.mark.parametrize("page", PAGE_FILES)
def test_results_pointing_at_an_unrelated_folder(open_app, tmp_path, page):
    (tmp_path / "notes.txt").write_text("hello")
    at = open_app(tmp_path, page)
    assert not at.exception, [e.value for e in at.exception]
    errors = messages(at, "error")
    assert len(errors) == 1 and f"`{tmp_path}` is not a results folder" in errors[0] and "notes.txt" in errors[0]


def _truncate(path: Path, keep: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.mark.parametrize(
    ("page", "file", "reason"),
    [
        (OVERVIEW, "summary.json", "not valid JSON"),
        (OVERVIEW, "claims.json", "not valid JSON"),
        (EXPERTS, "experts/gridworld/metrics.json", "not valid JSON"),
        (EXPERTS, "experts/gridworld/curve_train.csv", "looks truncated"),
        (EXPERTS, "experts/gridworld/trajectories.npz", "not a readable .npz"),
        (CURVES, "online/gridworld-evil/curves.csv", "looks truncated"),
        (REWARDS, "online/gridworld-evil/reward_maps_seed0.npz", "not a readable .npz"),
    ],
)
def test_truncated_file_is_named_and_the_rest_renders(open_app, complete_results, page, file, reason):
    _truncate(complete_results / file, 0.53)
    at = open_app(complete_results, page)
    assert not at.exception, [e.value for e in at.exception]
    errors = messages(at, "error")
    assert len(errors) == 1 and str(complete_results / file) in errors[0] and reason in errors[0], errors
    assert charts(at) or at.dataframe or at.markdown  # the other sections still render
