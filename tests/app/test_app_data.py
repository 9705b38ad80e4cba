"""Unit tests of the dashboard's readers (app/data.py) and figures (app/plots.py)."""

from __future__ import annotations

import ast
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from synthetic_results import write_synthetic_results

from app import array_files, curve_files, data, plots, tables

REPO = Path(__file__).resolve().parents[2]
APP_DIR = REPO / "app"


def test_results_dir_from_env(monkeypatch, tmp_path):
    monkeypatch.delenv(data.RESULTS_ENV_VAR, raising=False)
    assert data.results_dir() == data.REPO_ROOT / "results"
    monkeypatch.setenv(data.RESULTS_ENV_VAR, "elsewhere/results")
    assert data.results_dir() == data.REPO_ROOT / "elsewhere" / "results"
    monkeypatch.setenv(data.RESULTS_ENV_VAR, str(tmp_path))
    assert data.results_dir() == tmp_path


def _summary(rows: list[dict]) -> str:
    return json.dumps({"schema": 1, "rows": rows, "recovery": []})


def _row(seed: int, value: float | None, **extra) -> dict:
    row = {
        "stage": "online", "env": "gridworld", "method": "evil", "variant": None, "seed": seed,
        "dynamics": "train", "normalized_return": value, "return": value, "cross_entropy": None,
        "env_steps": 100, "wall_s": 1.0,
    }  # fmt: skip
    return {**row, **extra}


def test_summary_is_reread_when_the_file_changes(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text(_summary([_row(0, 0.5)]))
    assert data.load_summary(tmp_path)[0]["normalized_return"].tolist() == [0.5]
    path.write_text(_summary([_row(0, 0.7)]))
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))  # a clearly newer mtime
    assert data.load_summary(tmp_path)[0]["normalized_return"].tolist() == [0.7]


def test_summary_nulls_and_extra_keys(tmp_path):
    (tmp_path / "summary.json").write_text(_summary([_row(0, 0.5, note="x"), _row(1, 0.7)]))
    rows, recovery = data.load_summary(tmp_path)
    assert rows["variant"].tolist() == ["", ""]
    assert rows["cross_entropy"].isna().all()
    assert rows["note"].tolist()[0] == "x"
    assert recovery.empty and "rel_error" in recovery.columns
    table = tables.mean_se_table(rows)
    assert len(table) == 1 and table["seeds"][0] == 2
    assert table["normalized_return_mean"][0] == pytest.approx(0.6)
    assert table["normalized_return_se"][0] == pytest.approx(np.std([0.5, 0.7], ddof=1) / math.sqrt(2))
    assert math.isnan(table["cross_entropy_mean"][0])


@pytest.mark.parametrize(
    ("row", "reason"),
    [
        (_row(0, math.inf), "rows[0].normalized_return is inf"),
        (_row(0, "0.5"), "rows[0].normalized_return should be a number"),
        (_row(True, 0.5), "rows[0].seed should be an integer"),
        (_row(0, 0.5, dynamics="eval"), "rows[0].dynamics is 'eval'"),
    ],
)
def test_summary_rejects_bad_rows(tmp_path, row, reason):
    (tmp_path / "summary.json").write_text(_summary([row]))
    with pytest.raises(data.MalformedResult, match="summary.json") as info:
        data.load_summary(tmp_path)
    assert reason in str(info.value)


def test_missing_file_names_the_command(tmp_path):
    with pytest.raises(data.MissingResult) as info:
        curve_files.load_expert_curve("cartpole", "train", tmp_path)
    assert info.value.command == "dvc repro experts"
    assert "experts/cartpole/curve_train.csv" in str(info.value)


def test_table_order_and_formatting():
    rows = pd.DataFrame(
        [
            {**_row(0, 0.1), "method": "random", "variant": ""},
            {**_row(0, 0.9), "stage": "ablate", "variant": ""},
            {**_row(0, 0.8), "dynamics": "test", "variant": ""},
            {**_row(0, 0.9), "variant": ""},
            {**_row(0, 0.3), "stage": "zeta-new-stage", "variant": ""},
        ]
    )
    table = tables.mean_se_table(rows)
    assert list(zip(table["stage"], table["method"], table["dynamics"], strict=True)) == [
        ("online", "evil", "train"),
        ("online", "evil", "test"),
        ("online", "random", "train"),
        ("ablate", "evil", "train"),
        ("zeta-new-stage", "evil", "train"),
    ]
    assert tables.format_mean_se(0.81234, 0.0123) == "0.8123 ± 0.012"
    assert tables.format_mean_se(0.5, math.nan) == "0.5"
    assert tables.format_mean_se(1_966_080.0, 0.0) == "1,966,080 ± 0"
    assert tables.format_mean_se(math.nan, math.nan) == "—"


def test_pointmass_figure_without_obstacle():
    xy = np.full((3, 5, 2), np.nan)
    xy[:, :3] = np.arange(6).reshape(3, 2)
    goals = np.zeros((3, 2))
    with_obstacle = plots.pointmass_figure(xy, goals, np.array([0.0, 0.0, 0.5]), 1, "t")
    without = plots.pointmass_figure(xy, goals, np.array([0.0, 0.0, 0.0]), 1, "t")
    assert "obstacle" in [t.name for t in with_obstacle.data]
    assert "obstacle" not in [t.name for t in without.data]
    selected = next(t for t in without.data if t.name == "demo 1")
    assert len(selected.x) == 3  # NaN padding dropped


def test_gridworld_figure_skips_padding():
    walls = np.zeros((5, 5), dtype=bool)
    agent = np.array([[0, 0], [0, 1], [-1, -1], [-1, -1]])
    goals = np.array([[0, 1], [-1, -1]])
    fig = plots.gridworld_figure(walls, agent, goals, "t")
    traces = {t.name: t for t in fig.data}
    assert list(traces["agent"].x) == [0, 1] and list(traces["goal"].x) == [1]


def test_curve_stats_over_seeds():
    frame = pd.DataFrame(
        {
            "seed": [0, 0, 1, 1, 2],
            "step": [1, 2, 1, 2, 1],
            "env_steps": [10.0, 20.0, 10.0, 20.0, math.nan],
            "cross_entropy": [1.0, 0.5, 2.0, math.nan, 3.0],
        }
    )
    stats = curve_files.curve_stats(frame, "cross_entropy")
    assert stats["x"].tolist() == [1.0, 2.0] and stats["seeds"].tolist() == [3, 1]
    assert stats["mean"].tolist() == [2.0, 0.5]
    assert stats["se"][0] == pytest.approx(1.0 / math.sqrt(3)) and math.isnan(stats["se"][1])
    # Against env steps, seed 2 (no env steps) drops out of step 1.
    by_steps = curve_files.curve_stats(frame, "cross_entropy", "env_steps")
    assert by_steps["x"].tolist() == [10.0, 20.0] and by_steps["mean"].tolist() == [1.5, 0.5]
    assert curve_files.curve_stats(frame.assign(cross_entropy=math.nan), "cross_entropy").empty


def test_min_max_and_band_figure():
    np.testing.assert_allclose(plots.min_max(np.array([2.0, 4.0, np.nan, 3.0])), [0.0, 1.0, np.nan, 0.5])
    np.testing.assert_allclose(plots.min_max(np.array([-7.0, -7.0, np.nan])), [0.5, 0.5, np.nan])
    stats = pd.DataFrame({"x": [1.0, 2.0], "mean": [1.0, 2.0], "se": [0.5, math.nan], "seeds": [2, 1]})
    fig = plots.band_figure({"EvIL": stats}, {"EvIL": "#1f77b4"}, "t", "x", "y")
    band, line = fig.data
    assert band.name == "EvIL ± se" and line.name == "EvIL"
    assert list(band.y) == [1.5, 2.0, 2.0, 0.5]  # no band where se is unknown


def test_app_imports_only_plotting_and_data_libraries():
    """The dashboard reads files; it must never pull in JAX or the training code (the results contract, which
    the pipeline writes with, is pure Python)."""
    # dvc: the Sweeps page lists the experiments through DVC's Python API (imported only there, lazily).
    allowed = set(sys.stdlib_module_names) | {"streamlit", "plotly", "pandas", "numpy", "app", "dvc"}
    pure = ("evil.contract", "evil.reward_similarity")  # pure Python / numpy, no JAX
    for file in APP_DIR.rglob("*.py"):
        for node in ast.walk(ast.parse(file.read_text(), filename=str(file))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [f"{node.module}.{alias.name}" for alias in node.names]
            else:
                continue
            for name in names:
                ok = name.split(".")[0] in allowed or any(name == p or name.startswith(f"{p}.") for p in pure)
                assert ok, f"{file}: imports {name}"
    modules = ", ".join(f"app.{f.stem}" for f in sorted(APP_DIR.glob("*.py")) if f.stem != "main")
    code = f"import sys, {modules}; print(sorted(m for m in ('jax', 'pipeline') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == "[]", out.stdout


def test_expert_curve_allows_updates_without_a_finished_episode(tmp_path):
    # Reacher (T=200, 100 steps per update): every other PPO update finishes no episode, so its return is NaN.
    curve = tmp_path / "experts" / "reacher" / "curve_train.csv"
    curve.parent.mkdir(parents=True)
    curve.write_text("update,env_steps,true_return\n1,3200,nan\n2,6400,41.5\n")
    frame = curve_files.load_expert_curve("reacher", "train", tmp_path)
    assert math.isnan(frame["true_return"][0]) and frame["true_return"][1] == 41.5
    curve.write_text("update,env_steps,true_return\n1,nan,40.0\n")
    with pytest.raises(data.MalformedResult, match="env_steps"):
        curve_files.load_expert_curve("reacher", "train", tmp_path)


# ------------------------------------------------------------------------------ Validation dynamics (optional)


@pytest.mark.parametrize("with_val", [True, False])
def test_readers_take_validation_when_present(tmp_path, with_val):
    root = write_synthetic_results(tmp_path / "results", with_val=with_val)
    expected = ("train", "val", "test") if with_val else ("train", "test")
    assert tuple(data.load_expert_metrics("cartpole", root)["dynamics"]) == expected
    assert curve_files.expert_curve_dynamics("cartpole", root) == expected
    assert tuple(array_files.load_gridworld_demos(root)) == expected
    assert tuple(array_files.load_pointmass_demos(root)) == expected
    maps = array_files.load_gridworld_rewards("evil", 0, root)
    assert array_files.reward_map_dynamics(maps) == expected
    assert {f"{d}_stage{s}" for d in expected for s in (0, 1)} <= set(maps)
    if with_val:
        arrays = np.load(root / "experts" / "gridworld" / "trajectories.npz")
        np.testing.assert_array_equal(array_files.load_gridworld_demos(root)["val"]["walls"], arrays["val_walls"])


def test_required_dynamics_stay_required(tmp_path):
    """Validation is optional; train and test are not, with or without it."""
    root = write_synthetic_results(tmp_path / "results")
    file = root / "experts" / "gridworld" / "trajectories.npz"
    arrays = {k: v for k, v in np.load(file).items() if not k.startswith("test_")}
    np.savez(file, **arrays)
    with pytest.raises(data.MalformedResult, match="trajectories.npz") as info:
        array_files.load_gridworld_demos(root)
    assert "lacks array 'test_walls'" in str(info.value)
    metrics = root / "experts" / "reacher" / "metrics.json"
    metrics.write_text(json.dumps({"env": "reacher", "train": {}, "val": {}}))
    with pytest.raises(data.MalformedResult, match='"test" to be an object'):
        data.load_expert_metrics("reacher", root)
    # A missing required curve is still drawn for, so its loader reports it; a missing validation curve is skipped.
    (root / "experts" / "reacher" / "curve_test.csv").unlink()
    (root / "experts" / "reacher" / "curve_val.csv").unlink()
    assert curve_files.expert_curve_dynamics("reacher", root) == ("train", "test")
    with pytest.raises(data.MissingResult):
        curve_files.load_expert_curve("reacher", "test", root)


def test_final_numbers_include_validation_in_order():
    rows = pd.DataFrame(
        [
            {**_row(0, 0.7), "stage": "transfer", "dynamics": "test", "variant": ""},
            {**_row(0, 0.8), "stage": "transfer", "dynamics": "val", "variant": ""},
            {**_row(0, 0.6), "stage": "transfer", "dynamics": "train", "variant": ""},  # not a final number
            {**_row(0, 0.9), "variant": ""},
            {**_row(0, 0.5), "dynamics": "val", "variant": ""},  # online rows are train only
            {**_row(0, 1.0), "stage": "experts", "method": "expert", "dynamics": "val", "variant": ""},
            {**_row(0, 1.0), "stage": "experts", "method": "expert", "dynamics": "train", "variant": ""},
        ]
    )
    table = tables.final_numbers(rows, "gridworld")
    assert list(zip(table["method"], table["stage"], table["dynamics"], strict=True)) == [
        ("evil", "online", "train"),
        ("evil", "transfer", "val"),
        ("evil", "transfer", "test"),
        ("expert", "experts", "train"),
        ("expert", "experts", "val"),
    ]
    assert table["normalized_return_mean"].tolist()[:3] == [0.9, 0.8, 0.7]


def test_every_dynamics_has_a_colour_and_a_title():
    assert set(data.DYNAMICS) <= set(plots.DYNAMICS_COLOURS) and set(data.DYNAMICS) <= set(data.DYNAMICS_TITLES)
    assert len(set(plots.DYNAMICS_COLOURS.values())) == len(plots.DYNAMICS_COLOURS)
    assert data.dynamics_title("val") == "validation" and data.dynamics_title("test") == "test"
    assert set(data.REQUIRED_DYNAMICS) | set(data.OPTIONAL_DYNAMICS) == set(data.DYNAMICS)
    frame = pd.DataFrame({"update": [1], "env_steps": [10.0], "true_return": [1.0]})
    fig = plots.curves_figure({"val": frame, "test": frame}, "t", data.DYNAMICS_TITLES)
    assert [t.name for t in fig.data] == ["validation dynamics", "test dynamics"]
    assert fig.data[0].line.color == plots.DYNAMICS_COLOURS["val"]
