"""Every dashboard page renders on complete, empty, partial and broken results and shows the right numbers."""

from __future__ import annotations

import base64
import json
import math
import statistics
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from streamlit.testing.v1 import AppTest

APP_DIR = Path(__file__).resolve().parents[2] / "app"
# Every page file, so a page added later is covered without touching the tests.
PAGE_FILES = sorted(p.relative_to(APP_DIR).as_posix() for p in (APP_DIR / "views").glob("*.py"))
OVERVIEW = "views/overview.py"
EXPERTS = "views/experts.py"
CURVES = "views/curves.py"
REWARDS = "views/rewards.py"
SWEEPS = "views/sweeps.py"
# The Sweeps page reads the repository's dvc experiments ($EVIL_REPO), not the results folder: its own empty
# case (no experiments) is tested in test_app_sweeps.py.
RESULTS_PAGES = [p for p in PAGE_FILES if p != SWEEPS]


def messages(at: AppTest, kind: str) -> list[str]:
    return [element.value for element in getattr(at, kind)]


def charts(at: AppTest) -> list[dict]:
    return [json.loads(chart.proto.spec) for chart in at.get("plotly_chart")]


def plotly_array(value: dict | list) -> np.ndarray:
    """Plotly serialises numpy arrays as {"bdata": base64, "dtype": ...}; lists stay lists."""
    if isinstance(value, dict):
        array = np.frombuffer(base64.b64decode(value["bdata"]), dtype=value["dtype"])
        return array.reshape([int(n) for n in value["shape"].split(",")]) if "shape" in value else array
    return np.asarray(value, dtype=float)


def long_table(at: AppTest) -> pd.DataFrame:
    """The Overview's long table (every stage/env/method/variant/dynamics): the one with a stage column."""
    (table,) = [d.value for d in at.dataframe if {"stage", "method"} <= set(d.value.columns)]
    return table


def test_every_page_is_visited():
    assert {OVERVIEW, EXPERTS, CURVES, REWARDS, SWEEPS} <= set(PAGE_FILES)
    # A `pages/` folder beside main.py switches Streamlit to v1 multipage mode (see app/main.py).
    assert not (APP_DIR / "pages").exists()


@pytest.mark.parametrize("page", PAGE_FILES)
def test_page_renders_on_complete_results(open_app, complete_results, page):
    at = open_app(complete_results, page)
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error, messages(at, "error")
    assert not at.info, messages(at, "info")


@pytest.mark.parametrize("page", PAGE_FILES)
def test_page_renders_on_results_without_validation(open_app, results_without_val, page):
    """Results written before the validation dynamics existed (train and test only) still render in full."""
    at = open_app(results_without_val, page)
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error, messages(at, "error")
    assert not at.info, messages(at, "info")
    assert charts(at) or at.dataframe
    assert not any("validation" in fig["layout"]["title"]["text"] for fig in charts(at))


@pytest.mark.parametrize("page", RESULTS_PAGES)
def test_page_on_empty_results_says_what_to_run(open_app, empty_results, page):
    at = open_app(empty_results, page)
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error, messages(at, "error")
    infos = messages(at, "info")
    assert infos and all("dvc repro" in text for text in infos), infos


def test_overview_table_holds_mean_and_standard_error(open_app, complete_results):
    rows = json.loads((complete_results / "summary.json").read_text())["rows"]
    values = [
        r["normalized_return"]
        for r in rows
        if (r["stage"], r["env"], r["method"], r["dynamics"]) == ("transfer", "reacher", "bc", "test")
    ]
    assert len(values) == 3
    mean, se = statistics.mean(values), statistics.stdev(values) / math.sqrt(len(values))

    at = open_app(complete_results, OVERVIEW)
    table = long_table(at)
    row = table[
        (table["stage"] == "transfer")
        & (table["env"] == "reacher")
        & (table["method"] == "bc")
        & (table["dynamics"] == "test")
    ]
    assert len(row) == 1
    assert row.iloc[0]["seeds"] == 3
    assert row.iloc[0]["normalized return"] == f"{mean:.4g} ± {se:.2g}"
    # One table row per stage/env/method/variant/dynamics, none lost.
    keys = {(r["stage"], r["env"], r["method"], r["variant"], r["dynamics"]) for r in rows}
    assert len(table) == len(keys)
    # Contract order: stages as listed in the contract; train, then validation, then test.
    assert list(table["stage"].drop_duplicates())[:4] == ["experts", "online", "transfer", "underspecified"]
    assert list(table["dynamics"][:3]) == ["train", "validation", "test"]


def test_overview_shows_validation_rows(open_app, complete_results):
    rows = json.loads((complete_results / "summary.json").read_text())["rows"]
    values = [
        r["normalized_return"]
        for r in rows
        if (r["stage"], r["env"], r["method"], r["dynamics"]) == ("transfer", "gridworld", "evil", "val")
    ]
    assert len(values) == 3
    mean, se = statistics.mean(values), statistics.stdev(values) / math.sqrt(3)
    at = open_app(complete_results, OVERVIEW)
    table = long_table(at)
    transfer = table[(table["stage"] == "transfer") & (table["env"] == "gridworld") & (table["method"] == "evil")]
    assert list(transfer["dynamics"]) == ["train", "validation", "test"]
    assert transfer.iloc[1]["normalized return"] == f"{mean:.4g} ± {se:.2g}"
    assert "val" not in set(table["dynamics"])  # shown by its full name
    assert any("validation (`val`), where every hyperparameter choice" in t for t in messages(at, "caption"))


def test_overview_without_validation_rows(open_app, results_without_val):
    at = open_app(results_without_val, OVERVIEW)
    table = long_table(at)
    assert set(table["dynamics"]) == {"train", "test"}
    assert list(table["dynamics"][:2]) == ["train", "test"]


def test_overview_stage_filter(open_app, complete_results):
    at = open_app(complete_results, OVERVIEW)
    at.multiselect[0].set_value(["gravity"]).run()
    assert not at.exception
    assert set(long_table(at)["stage"]) == {"gravity"}
    at.multiselect[0].set_value([]).run()
    assert not at.exception and long_table(at).empty


def test_overview_lists_claims_with_verdict_badges(open_app, complete_results):
    at = open_app(complete_results, OVERVIEW)
    text = "\n".join(messages(at, "markdown"))
    assert ":green-badge[:material/check_circle: holds] **C1**" in text
    assert ":red-badge[:material/cancel: does not hold] **C3**" in text
    assert ":gray-badge[:material/schedule: not run] **C4**" in text
    assert "2 holds · 1 does not hold · 1 not run" in messages(at, "caption")


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        ("{not json", "not valid JSON"),
        ('{"schema": 2, "rows": []}', "schema"),
        ('{"schema": 1, "rows": [{"stage": "online"}]}', "rows[0] lacks"),
    ],
)
def test_malformed_summary_names_the_file(open_app, complete_results, content, reason):
    (complete_results / "summary.json").write_text(content)
    at = open_app(complete_results, OVERVIEW)
    assert not at.exception
    errors = messages(at, "error")
    assert len(errors) == 1 and str(complete_results / "summary.json") in errors[0] and reason in errors[0]
    # The claims below still render.
    assert any("**C1**" in text for text in messages(at, "markdown"))


def test_malformed_claims_names_the_file(open_app, complete_results):
    claims = json.loads((complete_results / "claims.json").read_text())
    claims["claims"][1]["verdict"] = "maybe"
    (complete_results / "claims.json").write_text(json.dumps(claims))
    at = open_app(complete_results, OVERVIEW)
    assert not at.exception
    errors = messages(at, "error")
    assert len(errors) == 1 and "claims.json" in errors[0] and "claims[1].verdict" in errors[0]


def test_experts_page_draws_demos_and_curves(open_app, complete_results):
    at = open_app(complete_results, EXPERTS)
    figures = charts(at)
    titles = [fig["layout"]["title"]["text"] for fig in figures]
    # gridworld and pointmass: train, validation, test, in that order
    assert [t for t in titles if "layout, trajectory 0" in t] == [
        f"{d} layout, trajectory 0" for d in ("train", "validation", "test")
    ]
    assert [t for t in titles if "dynamics, trajectory 0" in t] == [
        f"{d} dynamics, trajectory 0" for d in ("train", "validation", "test")
    ]
    assert sum("training curve" in t for t in titles) == 4  # one per env
    curve = next(fig for fig in figures if fig["layout"]["title"]["text"] == "CartPole: PPO expert training curve")
    names = [t["name"] for t in curve["data"]]
    assert names == ["train dynamics", "validation dynamics", "test dynamics"]
    assert len({t["line"]["color"] for t in curve["data"]}) == 3
    captions = messages(at, "caption")
    assert "Validation: every hyperparameter choice is made here." in captions
    assert "Test: reported only, never used to choose." in captions
    metrics = at.dataframe[0].value
    assert set(metrics["env"]) == {"gridworld", "reacher", "pointmass", "cartpole"}
    assert list(metrics.loc[metrics["env"] == "reacher", "dynamics"]) == ["train", "validation", "test"]
    assert {"expert_return", "random_return", "oracle_return"} <= set(metrics.columns)
    assert "note" not in metrics.columns  # non-numeric keys are not metrics


def test_experts_page_without_validation(open_app, results_without_val):
    at = open_app(results_without_val, EXPERTS)
    titles = [fig["layout"]["title"]["text"] for fig in charts(at)]
    grid = [t for t in titles if "layout, trajectory 0" in t]
    assert grid == ["train layout, trajectory 0", "test layout, trajectory 0"]
    assert sum("dynamics, trajectory 0" in t for t in titles) == 2
    curve = figures_by_title(at)["Gridworld: PPO expert training curve"]
    assert [t["name"] for t in curve["data"]] == ["train dynamics", "test dynamics"]
    metrics = at.dataframe[0].value
    assert set(metrics["dynamics"]) == {"train", "test"}


def test_experts_validation_selector(open_app, complete_results):
    at = open_app(complete_results, EXPERTS)
    at.number_input(key="grid-val-of-6").set_value(3).run()
    assert not at.exception
    grid = figures_by_title(at)["validation layout, trajectory 3"]
    demos = np.load(complete_results / "experts" / "gridworld" / "trajectories.npz")
    steps = int((demos["val_agent"][3] >= 0).all(axis=1).sum())
    path = trace(grid, "agent")
    np.testing.assert_array_equal(plotly_array(path["x"]), demos["val_agent"][3, :steps, 1])
    walls = grid["data"][0]  # the floor/wall heatmap is drawn first
    np.testing.assert_array_equal(plotly_array(walls["z"]), demos["val_walls"].astype(int))


def test_experts_trajectory_selector(open_app, complete_results):
    at = open_app(complete_results, EXPERTS)
    at.number_input(key="grid-test-of-6").set_value(4).run()
    at.number_input(key="pm-train-of-8").set_value(7).run()
    assert not at.exception
    titles = [fig["layout"]["title"]["text"] for fig in charts(at)]
    assert "test layout, trajectory 4" in titles and "train dynamics, trajectory 7" in titles
    grid = next(fig for fig in charts(at) if fig["layout"]["title"]["text"] == "test layout, trajectory 4")
    demos = np.load(complete_results / "experts" / "gridworld" / "trajectories.npz")
    steps = int((demos["test_agent"][4] >= 0).all(axis=1).sum())
    path = next(trace for trace in grid["data"] if trace.get("name") == "agent")
    np.testing.assert_array_equal(plotly_array(path["x"]), demos["test_agent"][4, :steps, 1])
    np.testing.assert_array_equal(plotly_array(path["y"]), demos["test_agent"][4, :steps, 0])


def test_experts_missing_files_are_named_per_section(open_app, complete_results):
    (complete_results / "experts" / "reacher" / "curve_test.csv").unlink()
    (complete_results / "experts" / "pointmass" / "trajectories.npz").unlink()
    at = open_app(complete_results, EXPERTS)
    assert not at.exception and not at.error
    infos = messages(at, "info")
    assert len(infos) == 2 and all("dvc repro experts" in text for text in infos)
    assert any("reacher/curve_test.csv" in text for text in infos)
    assert any("pointmass/trajectories.npz" in text for text in infos)
    figures = {fig["layout"]["title"]["text"]: fig for fig in charts(at)}
    assert len(figures) == 7  # 10 less the three point-mass demo figures
    # The reacher curve still shows its train and validation lines.
    names = [t["name"] for t in figures["Reacher: PPO expert training curve"]["data"]]
    assert names == ["train dynamics", "validation dynamics"]


@pytest.mark.parametrize(
    ("path", "content", "reason"),
    [
        ("gridworld/trajectories.npz", b"PK not a zip", "not a readable .npz"),
        ("cartpole/curve_train.csv", b"update,steps\n1,2\n", "header lacks env_steps, true_return"),
        ("reacher/metrics.json", b'{"env": "reacher", "train": {}}', '"test" to be an object'),
        ("reacher/metrics.json", b'{"env": "reacher", "train": {}, "val": 3, "test": {}}', '"val" to be an object'),
        ("cartpole/curve_val.csv", b"update,env_steps\n1,2\n", "header lacks true_return"),
    ],
)
def test_experts_malformed_file_is_named(open_app, complete_results, path, content, reason):
    (complete_results / "experts" / path).write_bytes(content)
    at = open_app(complete_results, EXPERTS)
    assert not at.exception
    errors = messages(at, "error")
    assert len(errors) == 1 and path in errors[0] and reason in errors[0], errors


def test_experts_wrong_array_dtype_is_named(open_app, complete_results):
    file = complete_results / "experts" / "gridworld" / "trajectories.npz"
    arrays = dict(np.load(file))
    arrays["train_walls"] = arrays["train_walls"].astype(np.float32)
    np.savez(file, **arrays)
    at = open_app(complete_results, EXPERTS)
    errors = messages(at, "error")
    assert len(errors) == 1 and "trajectories.npz" in errors[0] and "train_walls has dtype float32" in errors[0]


@pytest.mark.parametrize(
    ("file", "edit", "reason"),
    [
        ("gridworld", {"val_walls": np.zeros((5, 5), dtype=np.float32)}, "val_walls has dtype float32"),
        ("gridworld", {"val_agent": None}, "lacks array 'val_agent'"),
        ("pointmass", {"val_obstacle": np.zeros(2, dtype=np.float32)}, "val_obstacle has shape (2,)"),
        ("pointmass", {"val_goal": None}, "lacks array 'val_goal'"),
    ],
)
def test_experts_malformed_validation_arrays_are_named(open_app, complete_results, file, edit, reason):
    """A file that has validation arrays must hold all of them, well formed, like train and test."""
    path = complete_results / "experts" / file / "trajectories.npz"
    arrays = {**np.load(path), **edit}
    np.savez(path, **{key: value for key, value in arrays.items() if value is not None})
    at = open_app(complete_results, EXPERTS)
    assert not at.exception
    errors = messages(at, "error")
    assert len(errors) == 1 and f"{file}/trajectories.npz" in errors[0] and reason in errors[0], errors


def test_overview_with_files_but_no_rows(open_app, empty_results):
    (empty_results / "summary.json").write_text('{"schema": 1, "rows": [], "recovery": []}')
    (empty_results / "claims.json").write_text('{"schema": 1, "claims": []}')
    at = open_app(empty_results, OVERVIEW)
    assert not at.exception and not at.error
    infos = messages(at, "info")
    assert len(infos) == 2 and all("no" in text and "dvc repro" in text for text in infos), infos


# ------------------------------------------------------------------------------------ Training curves


def figures_by_title(at: AppTest) -> dict[str, dict]:
    return {fig["layout"]["title"]["text"]: fig for fig in charts(at)}


def trace(fig: dict, name: str) -> dict:
    return next(t for t in fig["data"] if t.get("name") == name)


def test_curves_mean_and_se_match_the_csv(open_app, complete_results):
    frame = pd.read_csv(complete_results / "online" / "gridworld-airl" / "curves.csv")
    at12 = frame[frame["step"] == 12]
    values = at12["true_return"].tolist()
    assert len(values) == 3
    mean, se = statistics.mean(values), statistics.stdev(values) / math.sqrt(3)

    at = open_app(complete_results, CURVES)
    figures = figures_by_title(at)
    # Methods together: true return against environment steps, the one axis that means the same for all.
    fig = figures["Gridworld: true return against environment steps"]
    assert fig["layout"]["xaxis"]["title"]["text"] == "environment steps"
    line, band = trace(fig, "AIRL"), trace(fig, "AIRL ± se")
    x, y = plotly_array(line["x"]), plotly_array(line["y"])
    i = int(np.flatnonzero(x == at12["env_steps"].mean())[0])
    assert y[i] == pytest.approx(mean) and plotly_array(line["customdata"])[i, 0] == pytest.approx(se)
    # The band runs along the top (mean + se) and back along the bottom (mean - se).
    upper = plotly_array(band["y"])[: len(x)]
    lower = plotly_array(band["y"])[len(x) :][::-1]
    assert upper[i] == pytest.approx(mean + se) and lower[i] == pytest.approx(mean - se)
    # BC has no return during training: no line, and the caption says so.
    assert {t["name"] for t in fig["data"]} == {"EvIL", "EvIL ± se", "AIRL", "AIRL ± se"}
    assert any("BC: no true return during training" in text for text in messages(at, "caption"))


def test_curves_each_method_on_its_own_axis_says_what_it_is(open_app, complete_results):
    airl = complete_results / "online" / "gridworld-airl" / "curves.csv"
    pd.read_csv(airl).assign(cross_entropy=math.nan).to_csv(airl, index=False)  # as pipeline/methods.py writes it
    at = open_app(complete_results, CURVES)
    figures = figures_by_title(at)
    for method, step, name in (
        ("evil", "generation", "EvIL: fitness: cross-entropy of the ES mean's k-step agent on the TRAINING demos"),
        ("bc", "epoch", "BC: validation loss: cross-entropy on held-out demos"),
    ):
        frame = pd.read_csv(complete_results / "online" / f"gridworld-{method}" / "curves.csv")
        fig = figures[f"Gridworld: {method.upper() if method == 'bc' else 'EvIL'} per {step}"]
        assert fig["layout"]["xaxis"]["title"]["text"] == step
        assert fig["layout"]["yaxis"]["title"]["text"] == "cross-entropy (nats)"
        # One method per chart; EvIL's also has the same agent off the fit (held-out demos), dashed.
        held = {"EvIL: the same agent's cross-entropy on held-out demos"} if method == "evil" else set()
        assert {t["name"] for t in fig["data"]} == {n for h in (name, *held) for n in (h, f"{h} ± se")}
        expected = frame.groupby("step")["cross_entropy"].mean().to_numpy()
        np.testing.assert_allclose(plotly_array(trace(fig, name)["y"]), expected)
    # AIRL records no cross-entropy while it trains: its own chart is its return per iteration.
    airl = figures["Gridworld: AIRL per iteration"]
    assert {t["name"] for t in airl["data"]} == {"AIRL: true return", "AIRL: true return ± se"}
    captions = " ".join(messages(at, "caption"))
    assert "nats" in captions and "can be negative" in captions and "each has its own chart" in captions


@pytest.mark.parametrize("bc_env_steps", [math.nan, 0.0])
def test_curves_shared_axis_leaves_out_methods_without_environment_steps(open_app, complete_results, bc_env_steps):
    bc = complete_results / "online" / "reacher-bc" / "curves.csv"
    pd.read_csv(bc).assign(env_steps=bc_env_steps, true_return=1.0).to_csv(bc, index=False)
    frame = pd.read_csv(complete_results / "online" / "reacher-evil" / "curves.csv")
    at = open_app(complete_results, CURVES)
    fig = figures_by_title(at)["Reacher: true return against environment steps"]
    np.testing.assert_allclose(plotly_array(trace(fig, "EvIL")["x"]), sorted(frame["env_steps"].unique()))
    assert "BC" not in {t["name"] for t in fig["data"]}  # BC takes no environment steps


def test_curves_smoothing_is_a_rolling_mean(open_app, complete_results):
    frame = pd.read_csv(complete_results / "online" / "gridworld-evil" / "curves.csv")
    raw = frame.groupby("step")["cross_entropy"].mean()
    at = open_app(complete_results, CURVES)
    at.select_slider(key="curves-smooth").set_value(5).run()
    assert not at.exception
    fig = figures_by_title(at)["Gridworld: EvIL per generation"]
    name = next(t["name"] for t in fig["data"] if not t["name"].endswith("± se"))
    expected = raw.rolling(5, center=True, min_periods=1).mean().to_numpy()
    np.testing.assert_allclose(plotly_array(trace(fig, name)["y"]), expected)


def test_curves_caption_counts_seeds_present_at_each_point(open_app, complete_results):
    file = complete_results / "online" / "gridworld-airl" / "curves.csv"
    frame = pd.read_csv(file)
    # Cut at a row boundary: seed 2 stops at iteration 20 of 30 (what a copy interrupted between rows leaves).
    frame[(frame["seed"] < 2) | (frame["step"] <= 20)].to_csv(file, index=False)
    at = open_app(complete_results, CURVES)
    captions = " ".join(messages(at, "caption"))
    assert "AIRL: 3 seeds (0, 1, 2); only 2 at 10 of 30 iterations, from 21 (seed 2 stops at 20)" in captions
    assert "EvIL: 3 seeds (0, 1, 2) at every generation" in captions
    line = trace(figures_by_title(at)["Gridworld: true return against environment steps"], "AIRL")
    assert list(plotly_array(line["customdata"])[:, 1][-10:]) == [2] * 10


def test_curves_show_nonfinite_members_when_recorded(open_app, complete_results):
    file = complete_results / "online" / "reacher-evil" / "curves.csv"
    frame = pd.read_csv(file)
    frame.assign(nonfinite_members=(frame["step"] % 7 == 0).astype(float) * 2).to_csv(file, index=False)
    at = open_app(complete_results, CURVES)
    figures = figures_by_title(at)
    fig = figures["Reacher: EvIL members with a non-finite fitness"]
    y = plotly_array(trace(fig, "non-finite members")["y"])
    assert y.max() == 2.0 and y.min() == 0.0
    assert "Gridworld: EvIL members with a non-finite fitness" not in figures  # absent column: no chart


def test_curves_show_evil_diagnostics(open_app, complete_results):
    frame = pd.read_csv(complete_results / "online" / "gridworld-evil" / "curves.csv")
    at = open_app(complete_results, CURVES)
    figures = figures_by_title(at)
    fitness = figures["Gridworld: EvIL fitness and its bound"]
    bound = trace(fitness, "true reward at the same k (bound)")
    assert bound["line"]["dash"] == "dash"
    expected = frame.groupby("step")["true_fitness"].mean().to_numpy()
    np.testing.assert_allclose(plotly_array(bound["y"]), expected)
    null = trace(fitness, "null reward R = 0 at the same k")
    assert null["line"]["dash"] == "dash" and null["line"]["color"] != bound["line"]["color"]
    np.testing.assert_allclose(plotly_array(null["y"]), frame.groupby("step")["null_fitness"].mean().to_numpy())
    k = trace(figures["Reacher: EvIL inner-loop length"], "k")
    assert set(plotly_array(k["y"])) == {1.0, 2.0, 4.0, 8.0}


def test_curves_show_evil_heldout_cross_entropy_beside_its_fitness(open_app, complete_results):
    grid = pd.read_csv(complete_results / "online" / "gridworld-evil" / "curves.csv")
    file = complete_results / "online" / "reacher-evil" / "curves.csv"
    held_columns = ["heldout_cross_entropy", "true_heldout_ce", "null_heldout_ce"]
    pd.read_csv(file).drop(columns=held_columns).to_csv(file, index=False)
    at = open_app(complete_results, CURVES)
    figures = figures_by_title(at)
    mean = lambda column: grid.groupby("step")[column].mean().to_numpy()
    held = figures["Gridworld: EvIL on held-out demos and its bound"]
    for name, column in (
        ("EvIL (learned reward): the same agent on held-out demos", "heldout_cross_entropy"),
        ("true reward at the same k (bound)", "true_heldout_ce"),
        ("null reward R = 0 at the same k", "null_heldout_ce"),
    ):
        np.testing.assert_allclose(plotly_array(trace(held, name)["y"]), mean(column), rtol=1e-6)
    own = figures["Gridworld: EvIL per generation"]
    fit = trace(own, "EvIL: fitness: cross-entropy of the ES mean's k-step agent on the TRAINING demos")
    off = trace(own, "EvIL: the same agent's cross-entropy on held-out demos")
    np.testing.assert_allclose(plotly_array(fit["y"]), mean("cross_entropy"), rtol=1e-6)
    np.testing.assert_allclose(plotly_array(off["y"]), mean("heldout_cross_entropy"), rtol=1e-6)
    assert off["line"]["dash"] == "dash" and fit["line"].get("dash") in (None, "solid")
    # A run that did not record it (older results): no held-out chart, one line on its own axis.
    assert "Reacher: EvIL on held-out demos and its bound" not in figures
    names = [t["name"] for t in figures["Reacher: EvIL per generation"]["data"] if t.get("showlegend", True)]
    assert names == ["EvIL: fitness: cross-entropy of the ES mean's k-step agent on the TRAINING demos"]


def test_curves_final_numbers(open_app, complete_results):
    rows = json.loads((complete_results / "summary.json").read_text())["rows"]

    def values(stage, method, dynamics):
        keys = (stage, "gridworld", method, dynamics)
        return [r["normalized_return"] for r in rows if (r["stage"], r["env"], r["method"], r["dynamics"]) == keys]

    def shown(values):
        return f"{statistics.mean(values):.4g} ± {statistics.stdev(values) / math.sqrt(len(values)):.2g}"

    at = open_app(complete_results, CURVES)
    table = at.dataframe[0].value  # the Gridworld tab comes first
    assert list(zip(table["method"], table["dynamics"], table["stage"], strict=True)) == [
        ("EvIL", "train", "online"), ("EvIL", "validation", "transfer"), ("EvIL", "test", "transfer"),
        ("BC", "train", "online"), ("BC", "validation", "transfer"), ("BC", "test", "transfer"),
        ("AIRL", "train", "online"), ("AIRL", "validation", "transfer"), ("AIRL", "test", "transfer"),
        ("expert", "train", "experts"), ("expert", "validation", "experts"), ("expert", "test", "experts"),
        ("random", "train", "experts"), ("random", "validation", "experts"), ("random", "test", "experts"),
    ]  # fmt: skip
    airl = table[table["method"] == "AIRL"].set_index("dynamics")
    assert airl.loc["test", "normalized return"] == shown(values("transfer", "airl", "test"))
    assert airl.loc["validation", "normalized return"] == shown(values("transfer", "airl", "val"))
    # The online stage's test-dynamics rows and the transfer stage's train rows are not final numbers.
    assert len(values("online", "airl", "test")) == 3 and len(values("transfer", "airl", "train")) == 3
    assert any("validation dynamics (where every hyperparameter choice" in t for t in messages(at, "caption"))


def test_curves_final_numbers_without_validation(open_app, results_without_val):
    at = open_app(results_without_val, CURVES)
    table = at.dataframe[0].value
    assert list(table["dynamics"][:2]) == ["train", "test"] and "validation" not in set(table["dynamics"])


def test_curves_missing_method_names_its_stage(open_app, complete_results):
    (complete_results / "online" / "reacher-bc" / "curves.csv").unlink()
    at = open_app(complete_results, CURVES)
    assert not at.exception and not at.error
    infos = messages(at, "info")
    assert len(infos) == 1 and "reacher-bc/curves.csv" in infos[0] and "dvc repro online@reacher-bc" in infos[0]
    fig = figures_by_title(at)["Reacher: true return against environment steps"]
    assert {t["name"] for t in fig["data"]} == {"EvIL", "EvIL ± se", "AIRL", "AIRL ± se"}
    assert "Reacher: BC per epoch" not in figures_by_title(at)


@pytest.mark.parametrize(
    ("edit", "reason"),
    [
        (lambda text: text.replace("cross_entropy", "ce"), "header lacks cross_entropy"),
        (lambda text: text.replace("\n0,3,", "\n0,3x,", 1), "column step holds '3x'"),
        (lambda text: text.replace("\n0,3,", "\n0,2,", 1), "holds seed 0, step 2 more than once"),
        (lambda text: text.split("\n")[0], "has a header but no rows"),
    ],
)
def test_curves_malformed_csv_names_the_file(open_app, complete_results, edit, reason):
    file = complete_results / "online" / "gridworld-airl" / "curves.csv"
    file.write_text(edit(file.read_text()))
    at = open_app(complete_results, CURVES)
    assert not at.exception
    errors = messages(at, "error")
    assert len(errors) == 1 and "gridworld-airl/curves.csv" in errors[0] and reason in errors[0], errors
    assert "Gridworld: true return against environment steps" in figures_by_title(at)  # EvIL still drawn
    assert "Gridworld: BC per epoch" in figures_by_title(at)


# --------------------------------------------------------------------------------------------- Rewards


def heatmap(fig: dict) -> np.ndarray:
    return plotly_array(trace(fig, "reward")["z"])


def test_rewards_page_draws_each_layout_and_stage_beside_the_truth(open_app, complete_results):
    maps = np.load(complete_results / "online" / "gridworld-evil" / "reward_maps_seed0.npz")
    at = open_app(complete_results, REWARDS)
    figures = figures_by_title(at)
    grid = {title: fig for title, fig in figures.items() if "stage" in title}
    stages = ("stage 0", "stage 1")
    expected = {f"true reward, {s}" for s in stages}
    expected |= {f"EvIL, {layout} layout, {s}" for layout in ("train", "validation", "test") for s in stages}
    assert set(grid) == expected
    # Per stage: the truth, then train, validation and test, left to right.
    assert [t for t in grid if t.endswith("stage 0")] == [
        "true reward, stage 0",
        *(f"EvIL, {d} layout, stage 0" for d in ("train", "validation", "test")),
    ]
    validation = grid["EvIL, validation layout, stage 0"]
    np.testing.assert_allclose(plotly_array(trace(validation, "reward")["customdata"]), maps["val_stage0"])
    assert np.isnan(heatmap(validation)[maps["val_walls"]]).all()
    for title, fig in grid.items():
        z = heatmap(fig)
        assert z.shape == (5, 5) and np.nanmin(z) == 0.0 and np.nanmax(z) == 1.0, title  # min-max scaled
    learned = grid["EvIL, test layout, stage 1"]
    walls = maps["test_walls"]
    assert np.isnan(heatmap(learned)[walls]).all() and trace(learned, "wall")
    np.testing.assert_allclose(plotly_array(trace(learned, "reward")["customdata"]), maps["test_stage1"])  # raw values
    assert trace(learned, "goal 1 (found)") and trace(learned, "goal 2")
    assert not any(t.get("name") == "wall" for t in grid["true reward, stage 0"]["data"])
    reacher = {title for title in figures if "stage" not in title and "every seed" not in title}
    assert reacher == {"true reward", "EvIL seed 0"}
    assert any("min-max scaled" in text for text in messages(at, "caption"))


def test_rewards_page_without_validation(open_app, results_without_val):
    at = open_app(results_without_val, REWARDS)
    grid = [title for title in figures_by_title(at) if "stage 1" in title]
    assert grid == ["true reward, stage 1", "EvIL, train layout, stage 1", "EvIL, test layout, stage 1"]


def test_rewards_method_and_seed_selectors(open_app, complete_results):
    at = open_app(complete_results, REWARDS)
    at.radio(key="rw-reacher-method").set_value("airl").run()
    at.selectbox(key="rw-reacher-airl-seed").set_value(2).run()
    assert not at.exception
    maps = np.load(complete_results / "online" / "reacher-airl" / "reward_maps_seed2.npz")
    fig = figures_by_title(at)["AIRL seed 2"]
    np.testing.assert_allclose(plotly_array(trace(fig, "reward")["customdata"]), maps["learned"], rtol=1e-6)
    np.testing.assert_allclose(plotly_array(trace(fig, "goal")["x"]), maps["goal"][:1])


def test_rewards_missing_method_names_its_stage(open_app, complete_results):
    for file in (complete_results / "online" / "gridworld-airl").glob("reward_maps_seed*.npz"):
        file.unlink()
    at = open_app(complete_results, REWARDS)
    at.radio(key="rw-gridworld-method").set_value("airl").run()
    assert not at.exception and not at.error
    infos = messages(at, "info")
    assert len(infos) == 1 and "dvc repro online@gridworld-airl" in infos[0], infos
    assert "EvIL seed 0" in figures_by_title(at)  # the reacher tab still draws


@pytest.mark.parametrize(
    ("path", "edit", "reason"),
    [
        ("gridworld-evil/reward_maps_seed0.npz", None, "not a readable .npz"),
        ("gridworld-evil/reward_maps_seed0.npz", {"test_stage1": np.zeros((4, 5))}, "test_stage1 has shape (4, 5)"),
        ("gridworld-evil/reward_maps_seed0.npz", {"goals": np.array([[0, 9], [4, 0]])}, "goals should be"),
        ("gridworld-evil/reward_maps_seed0.npz", {"val_stage1": np.zeros((4, 5))}, "val_stage1 has shape (4, 5)"),
        ("gridworld-airl/reward_maps_seed0.npz", {"val_walls": np.zeros((4, 5), bool)}, "val_walls (4, 5)"),
        ("gridworld-evil/reward_maps_seed0.npz", {"val_stage0": None}, "lacks array 'val_stage0'"),
        ("reacher-evil/reward_maps_seed0.npz", {"learned": np.zeros((41, 40))}, "learned has shape (41, 40)"),
        ("reacher-evil/reward_maps_seed0.npz", {"x": np.arange(41)}, "x has dtype int64, expected float"),
    ],
)
def test_rewards_malformed_npz_names_the_file(open_app, complete_results, path, edit, reason):
    file = complete_results / "online" / path
    if edit is None:
        file.write_bytes(b"PK not a zip")
    else:
        arrays = {**np.load(file), **edit}
        np.savez(file, **{key: value for key, value in arrays.items() if value is not None})
    at = open_app(complete_results, REWARDS)
    if path.startswith("gridworld-airl"):
        at.radio(key="rw-gridworld-method").set_value("airl").run()
    assert not at.exception
    errors = messages(at, "error")
    assert len(errors) == 1 and path in errors[0] and reason in errors[0], errors
