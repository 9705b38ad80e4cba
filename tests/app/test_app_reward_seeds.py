"""The Rewards page's all-seeds grid (one colour scale) and each seed's similarity to the true reward."""

from __future__ import annotations

import numpy as np
import pytest
from test_app_pages import REWARDS, figures_by_title, messages, plotly_array

from app import reward_seeds

GRID_TITLE = "Gridworld: EvIL, every seed beside the true reward (train layout)"
REACHER_TITLE = "Reacher: EvIL, every seed beside the true reward"


def heatmaps(fig: dict) -> list[dict]:
    return [t for t in fig["data"] if t["type"] == "heatmap"]


def similarity(at, column: str):
    (table,) = [d.value for d in at.dataframe if column in d.value.columns]
    return table


def corr(a, b) -> float:
    keep = np.isfinite(a) & np.isfinite(b)
    return float(np.corrcoef(a[keep], b[keep])[0, 1])


def test_all_seeds_share_one_colour_scale(open_app, complete_results):
    folder = complete_results / "online" / "gridworld-evil"
    maps = {s: np.load(folder / f"reward_maps_seed{s}.npz") for s in (0, 1, 2)}
    at = open_app(complete_results, REWARDS)
    fig = figures_by_title(at)[GRID_TITLE]
    panels = heatmaps(fig)
    # Stage 0 row then stage 1 row; in each, the truth then seeds 0, 1, 2.
    assert [p["name"] for p in panels] == ["true reward", "seed 0", "seed 1", "seed 2"] * 2
    assert {p["coloraxis"] for p in panels} == {"coloraxis"}  # one colour axis, one colourbar
    z = [plotly_array(p["z"]) for p in panels]
    walls = maps[0]["train_walls"]
    # Seed 1, standardised together over its two stages, walls left out.
    seed1 = np.stack([np.where(walls, np.nan, maps[1][f"train_stage{s}"]) for s in (0, 1)])
    expected = (seed1 - np.nanmean(seed1)) / np.nanstd(seed1)
    np.testing.assert_allclose(z[2], expected[0], atol=1e-5)
    np.testing.assert_allclose(z[6], expected[1], atol=1e-5)
    finite = np.concatenate([v[np.isfinite(v)] for v in z])
    assert fig["layout"]["coloraxis"]["cmin"] == pytest.approx(finite.min())
    assert fig["layout"]["coloraxis"]["cmax"] == pytest.approx(finite.max())

    at.radio(key="rw-gridworld-scale").set_value("raw").run()
    fig = figures_by_title(at)[GRID_TITLE]
    np.testing.assert_allclose(plotly_array(heatmaps(fig)[1]["z"]), np.where(walls, np.nan, maps[0]["train_stage0"]))
    raw = [plotly_array(p["z"]) for p in heatmaps(fig)]
    assert fig["layout"]["coloraxis"]["cmax"] == pytest.approx(max(np.nanmax(v) for v in raw))

    at.radio(key="rw-gw-layout").set_value("test").run()
    title = GRID_TITLE.replace("train layout", "test layout")
    seed0 = plotly_array(heatmaps(figures_by_title(at)[title])[1]["z"])
    assert np.isnan(seed0[maps[0]["test_walls"]]).all()


def test_similarity_per_seed_matches_pearson_and_epic(open_app, complete_results):
    folder = complete_results / "online" / "gridworld-evil"
    at = open_app(complete_results, REWARDS)
    table = similarity(at, "layout")
    assert len(table) == 3 * 3  # seeds x (train, val, test) layouts
    for seed in (0, 1, 2):
        maps = np.load(folder / f"reward_maps_seed{seed}.npz")
        for layout in ("train", "val", "test"):
            walls = maps[f"{layout}_walls"]
            learned = np.stack([np.where(walls, np.nan, maps[f"{layout}_stage{s}"]) for s in (0, 1)]).ravel()
            true = np.stack([np.where(walls, np.nan, maps[f"true_stage{s}"]) for s in (0, 1)]).ravel()
            (row,) = table[(table["seed"] == seed) & (table["layout"] == layout)].to_dict("records")
            r = corr(learned, true)
            assert row["Pearson r, map states"] == pytest.approx(r, abs=1e-6)
            assert row["EPIC distance, map states"] == pytest.approx(np.sqrt((1 - r) / 2), abs=1e-6)
            assert row["map states"] == 2 * (~walls).sum()
            if layout == "train":  # the demos' states are recorded for the train layout
                demo = corr(maps["demo_learned"].astype(float), maps["demo_true"].astype(float))
                assert row["Pearson r, demo states"] == pytest.approx(demo, abs=1e-6) and row["demo states"] == 40
            else:
                assert np.isnan(row["Pearson r, demo states"])
    # The synthetic rewards peak near the goals: positively correlated, EPIC below the unrelated 0.71.
    assert (table["Pearson r, map states"] > 0).all() and (table["EPIC distance, map states"] < 0.71).all()
    # Reacher files hold no demo rewards: the caption says so, the column is empty.
    reacher = [d.value for d in at.dataframe if "Pearson r, map states" in d.value.columns and "layout" not in
               d.value.columns][0]  # fmt: skip
    assert reacher["Pearson r, demo states"].isna().all()
    assert any("these files do not hold them" in c for c in messages(at, "caption"))
    assert any("Pearson r" in c and "over 3 seed(s)" in c for c in messages(at, "caption"))


def test_malformed_demo_rewards_name_the_file(open_app, complete_results):
    path = complete_results / "online" / "gridworld-evil" / "reward_maps_seed1.npz"
    arrays = dict(np.load(path))
    arrays["demo_true"] = arrays["demo_true"][:5]
    np.savez(path, **arrays)
    at = open_app(complete_results, REWARDS)
    assert not at.exception
    assert any("reward_maps_seed1.npz" in e and "one length" in e for e in messages(at, "error"))


def test_standardise_keeps_the_relation_between_stages():
    a, b = np.array([[0.0, 2.0]]), np.array([[4.0, np.nan]])
    sa, sb = reward_seeds.standardise([a, b])
    values = np.array([0.0, 2.0, 4.0])
    np.testing.assert_allclose(sa, (a - 2.0) / values.std())
    assert sb[0, 0] == pytest.approx(2.0 / values.std()) and np.isnan(sb[0, 1])
    (flat,) = reward_seeds.standardise([np.full((2, 2), 3.0)])
    assert (flat == 0).all()  # a constant reward: all zero, not NaN
