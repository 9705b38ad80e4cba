"""The per-seed drilldown, the bridged expert curves and the comparison's table rules."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
from test_app_pages import CURVES, EXPERTS, figures_by_title, messages, plotly_array, trace

from app import tables


def test_per_seed_curves_and_table_follow_the_seed_picker(open_app, complete_results):
    frame = pd.read_csv(complete_results / "online" / "gridworld-evil" / "curves.csv")
    rows = json.loads((complete_results / "summary.json").read_text())["rows"]
    at = open_app(complete_results, CURVES)
    assert "Gridworld: EvIL per generation, each seed" not in figures_by_title(at)  # off until asked for
    at.toggle(key="seeds-on-gridworld").set_value(True).run()
    fig = figures_by_title(at)["Gridworld: EvIL per generation, each seed"]
    assert [t["name"] for t in fig["data"]] == ["seed 0", "seed 1", "seed 2"]
    for seed in (0, 1, 2):
        expected = frame.loc[frame["seed"] == seed, "cross_entropy"].to_numpy()
        np.testing.assert_allclose(plotly_array(trace(fig, f"seed {seed}")["y"]), expected)

    at.multiselect(key="seeds-gridworld").set_value([1]).run()
    assert not at.exception
    fig = figures_by_title(at)["Gridworld: EvIL per generation, each seed"]
    assert [t["name"] for t in fig["data"]] == ["seed 1"]
    (table,) = [d.value for d in at.dataframe if "seed" in d.value.columns and "normalized return" in d.value.columns][
        :1
    ]
    assert set(table["seed"]) == {1}
    test_bc = table[(table["method"] == "BC") & (table["dynamics"] == "test")]
    (expected,) = [
        r["normalized_return"]
        for r in rows
        if (r["stage"], r["env"], r["method"], r["dynamics"], r["seed"]) == ("transfer", "gridworld", "bc", "test", 1)
    ]
    assert len(test_bc) == 1 and test_bc.iloc[0]["stage"] == "transfer"
    assert test_bc.iloc[0]["normalized return"] == expected
    # Train comes from the online stage only: one row per method and seed, never the transfer stage's train row.
    assert len(table[(table["method"] == "BC") & (table["dynamics"] == "train")]) == 1


def test_expert_curve_bridges_updates_without_a_return(open_app, complete_results):
    file = complete_results / "experts" / "gridworld" / "curve_train.csv"
    frame = pd.read_csv(file)
    frame.loc[frame.index % 2 == 1, "true_return"] = np.nan  # as Reacher's expert curve: every other row NaN
    frame.to_csv(file, index=False)
    at = open_app(complete_results, EXPERTS)
    fig = figures_by_title(at)["Gridworld: PPO expert training curve"]
    line = trace(fig, "train dynamics")
    y = plotly_array(line["y"])
    assert len(y) == len(frame) // 2 and np.isfinite(y).all()
    assert any("20 updates in which no episode finished" in c for c in messages(at, "caption"))


def _row(stage: str, method: str, dynamics: str, value: float, variant: str = "", seed: int = 0) -> dict:
    return {
        "stage": stage, "env": "gridworld", "method": method, "variant": variant, "seed": seed, "dynamics": dynamics,
        "normalized_return": value, "return": value, "cross_entropy": 1 - value, "env_steps": 0.0, "wall_s": 1.0,
    }  # fmt: skip


def test_comparison_cells_take_each_dynamics_from_its_stage():
    rows = pd.DataFrame(
        [
            _row("online", "evil", "train", 0.9),
            _row("online", "evil", "test", 0.1),  # not the test number: transfer has one
            _row("transfer", "evil", "test", 0.7),
            _row("transfer", "evil", "train", 0.2),  # not the train number: online has one
            _row("online", "bc", "test", 0.4),  # no transfer row for BC: the online stage's stands in
            _row("offline", "evil", "test", 0.5, variant="2a"),
            _row("experts", "expert", "test", 1.0),
        ]
    )
    cells = tables.comparison_cells(rows)
    got = {(c, d): (s, m) for c, d, s, m in zip(cells["column"], cells["dynamics"], cells["stage"],
                                                 cells["normalized_return_mean"], strict=True)}  # fmt: skip
    assert got == {
        ("EvIL", "train"): ("online", 0.9),
        ("EvIL", "test"): ("transfer", 0.7),
        ("BC", "test"): ("online", 0.4),
        ("EvIL · offline 2a", "test"): ("offline", 0.5),
    }
    matrix = tables.comparison_matrix(cells, "normalized_return")
    assert list(matrix.columns) == ["env", "dynamics", "EvIL", "BC", "EvIL · offline 2a"]
    test = matrix[matrix["dynamics"] == "test"].iloc[0]
    assert test["EvIL"] == "★ 0.7 (n=1)" and test["BC"] == "0.4 (n=1)"
    lowest = tables.comparison_matrix(cells, "cross_entropy")
    test = lowest[lowest["dynamics"] == "test"].iloc[0]  # cross-entropies: EvIL 0.3, BC 0.6, offline 0.5
    assert test["EvIL"].startswith("★ ") and not test["BC"].startswith("★ ")  # lower cross-entropy is better
