"""The Environment recovery page: truth / initial / estimate tables, the arena over generations, the gravity
estimate, and what it says about missing or damaged recovery files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from streamlit.testing.v1 import AppTest
from synthetic_results import write_synthetic_results
from test_app_pages import charts, messages, plotly_array

PAGE = "views/recovery.py"
OBSTACLE = "underspecified/obstacle"
NO_OBSTACLE = "underspecified/no-obstacle"
GRAVITY = "gravity/cartpole"


EXPERIMENTS = ("obstacle", "no-obstacle", "cartpole")  # the page's tab order


def table(at: AppTest, experiment: str, kind: str):
    """An experiment's per-seed ("seeds") or mean ("mean") table (AppTest exposes no dataframe keys: the page draws
    one of each per experiment, in tab order)."""
    column = {"seeds": "rel error", "mean": "estimate (mean ± se)"}[kind]
    found = [d.value for d in at.dataframe if column in d.value.columns]
    assert len(found) == len(EXPERIMENTS), f"{len(found)} {kind} tables"
    return found[EXPERIMENTS.index(experiment)]


def figure(at: AppTest, title_start: str) -> dict:
    (fig,) = [f for f in charts(at) if f["layout"]["title"]["text"].startswith(title_start)]
    return fig


def trace(fig: dict, name_start: str) -> dict:
    (found,) = [t for t in fig["data"] if t.get("name", "").startswith(name_start)]
    return found


def centre_and_radius(circle: dict) -> tuple[float, float, float]:
    x, y = plotly_array(circle["x"]), plotly_array(circle["y"])
    cx, cy = (x.max() + x.min()) / 2, (y.max() + y.min()) / 2
    return cx, cy, (x.max() - x.min()) / 2


def test_tables_show_truth_initial_estimate_and_mean(open_app, complete_results):
    doc = json.loads((complete_results / GRAVITY / "recovered.json").read_text())
    at = open_app(complete_results, PAGE)
    assert not at.exception and not at.error and not at.info
    seeds = table(at, "cartpole", "seeds")
    assert list(seeds["seed"]) == [s["seed"] for s in doc["seeds"]]
    for row, entry in zip(seeds.itertuples(), doc["seeds"], strict=True):
        g = entry["params"]["gravity"]
        assert (row.truth, row.initial, row.estimate) == (g["truth"], g["init"], g["estimate"])
        assert row._6 == pytest.approx(abs(g["estimate"] - g["truth"]))  # "abs error"
    mean = table(at, "cartpole", "mean")
    estimates = [s["params"]["gravity"]["estimate"] for s in doc["seeds"]]
    m, se = float(np.mean(estimates)), float(np.std(estimates, ddof=1) / math.sqrt(3))
    assert mean.iloc[0]["estimate (mean ± se)"] == f"{m:.4g} ± {se:.2g}"
    assert mean.iloc[0]["truth"] == doc["mean"]["gravity"]["truth"]
    assert mean.iloc[0]["initial"] == doc["seeds"][0]["params"]["gravity"]["init"]
    assert mean.iloc[0]["abs error of the mean"] == pytest.approx(abs(m - doc["mean"]["gravity"]["truth"]))
    # The Point-mass run: five parameters per seed, three seeds.
    pm_seeds = table(at, "obstacle", "seeds")
    assert len(pm_seeds) == 15 and set(pm_seeds["param"]) == {
        "goal_x", "goal_y", "obstacle_r", "obstacle_theta", "obstacle_radius"
    }  # fmt: skip


def test_no_obstacle_has_no_truth_and_shows_where_the_expert_goes(open_app, complete_results):
    at = open_app(complete_results, PAGE)
    mean = table(at, "no-obstacle", "mean")
    truth = dict(zip(mean["param"], mean["truth"], strict=True))
    assert math.isnan(truth["obstacle_r"]) and math.isnan(truth["obstacle_theta"]) and truth["obstacle_radius"] == 0
    assert any("no true obstacle" in w for w in messages(at, "warning"))
    arena = figure(at, "Point mass: no obstacle: seed")
    assert not [t for t in arena["data"] if t.get("name") == "true obstacle"]
    assert trace(arena, "recovered obstacle")
    visits = figure(at, "Point mass: no obstacle: where the expert goes")
    assert np.nansum(plotly_array(visits["data"][0]["z"])) > 0
    # The obstacle run does draw its true obstacle, where recovered.json says it is.
    doc = json.loads((complete_results / OBSTACLE / "recovered.json").read_text())
    truth = {k: v["truth"] for k, v in doc["seeds"][0]["params"].items()}
    cx, cy, radius = centre_and_radius(trace(figure(at, "Point mass: obstacle: seed"), "true obstacle"))
    r, theta = truth["obstacle_r"], truth["obstacle_theta"]
    assert (cx, cy, radius) == pytest.approx((r * math.cos(theta), r * math.sin(theta), truth["obstacle_radius"]))


def test_generation_slider_moves_the_recovered_obstacle_and_goal(open_app, complete_results):
    arena = np.load(complete_results / OBSTACLE / "arena.npz")
    at = open_app(complete_results, PAGE)
    (slider,) = [s for s in at.slider if s.key.startswith("rc-obstacle-gen")]
    generations = arena["history"].shape[1]
    assert slider.value == generations  # the final generation first

    def drawn(at: AppTest) -> tuple:
        fig = figure(at, "Point mass: obstacle: seed")
        goal = trace(fig, "recovered goal")
        return (goal["x"][0], goal["y"][0]), centre_and_radius(trace(fig, "recovered obstacle"))

    (gx, gy), (cx, cy, radius) = drawn(at)
    final = arena["history"][0, -1]
    assert (gx, gy) == pytest.approx(final[:2])
    assert (cx, cy, radius) == pytest.approx((final[2] * math.cos(final[3]), final[2] * math.sin(final[3]), final[4]))
    slider.set_value(3).run()
    (gx3, gy3), _ = drawn(at)
    assert (gx3, gy3) == pytest.approx(arena["history"][0, 2, :2]) and (gx3, gy3) != pytest.approx((gx, gy))
    assert "generation 3" in figure(at, "Point mass: obstacle: seed")["layout"]["title"]["text"]
    slider.set_value(0).run()  # the initial value
    (g0x, g0y), (c0x, c0y, r0) = drawn(at)
    inits = arena["inits"]
    assert (g0x, g0y, r0) == pytest.approx((inits[0], inits[1], inits[4]))
    # Another seed's path differs.
    (seed,) = [s for s in at.selectbox if s.key == "rc-obstacle-seed"]
    seed.set_value(1).run()
    [s for s in at.slider if s.key.startswith("rc-obstacle-gen")][0].set_value(3).run()
    assert drawn(at)[0] == pytest.approx(arena["history"][1, 2, :2])


def test_reward_fields_share_one_colour_scale(open_app, complete_results):
    arena = np.load(complete_results / OBSTACLE / "arena.npz")
    at = open_app(complete_results, PAGE)
    true = figure(at, "Point mass: obstacle: true reward")
    learned = figure(at, "Point mass: obstacle: recovered reward, seed 0")
    both = np.concatenate([arena["reward_true"].ravel(), arena["reward_learned"][0].ravel()])
    for fig in (true, learned):
        heat = fig["data"][0]
        assert (heat["zmin"], heat["zmax"]) == pytest.approx((both.min(), both.max()))
    assert np.allclose(plotly_array(learned["data"][0]["z"]), arena["reward_learned"][0])


def test_gravity_chart_has_a_line_per_seed_the_truth_and_the_initial_value(open_app, complete_results):
    at = open_app(complete_results, PAGE)
    fig = figure(at, "CartPole: gravity: gravity over generations")
    assert [t["name"] for t in fig["data"]] == ["seed 0", "seed 1", "seed 2"]
    lines = sorted(shape["y0"] for shape in fig["layout"]["shapes"])
    doc = json.loads((complete_results / GRAVITY / "recovered.json").read_text())
    g = doc["seeds"][0]["params"]["gravity"]
    assert lines == sorted([g["truth"], g["init"]])


def test_missing_arena_is_named_and_the_rest_still_draws(open_app, complete_results):
    (complete_results / OBSTACLE / "arena.npz").unlink()
    at = open_app(complete_results, PAGE)
    assert not at.exception and not at.error
    (info,) = messages(at, "info")
    assert f"{OBSTACLE}/arena.npz" in info and "dvc repro underspecified@obstacle" in info
    assert len(table(at, "obstacle", "seeds")) == 15  # the table still renders
    figure(at, "Point mass: obstacle: goal_x over generations")  # and the estimate chart
    figure(at, "Point mass: no obstacle: seed")  # and the other tab


def test_truncated_trajectory_is_named(open_app, complete_results):
    file = complete_results / GRAVITY / "trajectory.csv"
    file.write_text(file.read_text()[:-7])
    at = open_app(complete_results, PAGE)
    assert not at.exception
    (error,) = messages(at, "error")
    assert f"{GRAVITY}/trajectory.csv" in error and "truncated" in error
    assert len(table(at, "cartpole", "seeds")) == 3


@pytest.mark.parametrize(
    ("path", "content", "reason"),
    [
        (f"{OBSTACLE}/arena.npz", b"PK not a zip", "not a readable .npz"),
        (f"{GRAVITY}/recovered.json", b'{"params": ["gravity"], "seeds": []}', '"seeds" should be a non-empty list'),
        (f"{NO_OBSTACLE}/trajectory.csv", b"seed,generation\n0,1\n", "names no parameter column"),
    ],
)
def test_damaged_file_is_named(open_app, complete_results, path, content, reason):
    (complete_results / path).write_bytes(content)
    at = open_app(complete_results, PAGE)
    assert not at.exception
    (error,) = messages(at, "error")
    assert path in error and reason in error, error


def test_a_recovered_value_without_its_truth_key_is_named(open_app, complete_results):
    file = complete_results / OBSTACLE / "recovered.json"
    doc = json.loads(file.read_text())
    del doc["seeds"][1]["params"]["goal_y"]["init"]
    file.write_text(json.dumps(doc))
    at = open_app(complete_results, PAGE)
    (error,) = messages(at, "error")
    assert "seeds[1].params.goal_y.init is None" in error and "recovered.json" in error
    figure(at, "Point mass: obstacle: seed")  # the arena still draws


def test_results_without_recovery_say_not_run_yet(open_app, tmp_path):
    results = write_synthetic_results(tmp_path / "results", with_recovery=False)
    at = open_app(results, PAGE)
    assert not at.exception and not at.error
    (info,) = messages(at, "info")
    assert "not run yet" in info and "dvc repro underspecified@obstacle" in info and "gravity@cartpole" in info
    assert not charts(at)


def test_one_stage_missing_names_its_command(open_app, complete_results):
    for file in (complete_results / GRAVITY).iterdir():
        file.unlink()
    at = open_app(complete_results, PAGE)
    infos = messages(at, "info")
    assert len(infos) == 2 and all("dvc repro gravity@cartpole" in text for text in infos), infos
    assert any(f"{GRAVITY}/recovered.json" in t for t in infos) and any(f"{GRAVITY}/trajectory.csv" in t for t in infos)
