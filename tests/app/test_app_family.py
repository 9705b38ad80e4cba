"""The Transfer-over-families page: the spread over members, the return against the dynamics parameter, the
gridworld's worst members beside the judge, the family claims, and what it says about missing or damaged files."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from streamlit.testing.v1 import AppTest
from synthetic_family import EVIL_WORST, MEMBERS, write_family_results
from synthetic_results import write_synthetic_results
from test_app_pages import charts, messages, plotly_array

from app import family_plots as fp

PAGE = "views/family.py"
TITLES = ["EvIL", "BC", "AIRL", "true-reward judge"]
EVIL_PATHS = "transfer_family/gridworld-evil/paths.npz"
JUDGE_PATHS = "family/gridworld/paths.npz"
MEMBERS_JSON = "family/gridworld/members.json"


@pytest.fixture
def family_results(tmp_path: Path) -> Path:
    return write_family_results(write_synthetic_results(tmp_path / "results"))


def family_rows(results: Path, env: str, family: str) -> pd.DataFrame:
    rows = pd.DataFrame(json.loads((results / "summary.json").read_text())["family"])
    return rows[(rows["env"] == env) & (rows["family"] == family)]


def means(results: Path, env: str, family: str, method: str) -> pd.Series:
    """Mean normalised return over seeds per member, straight from summary.json."""
    rows = family_rows(results, env, family)
    return rows[rows["method"] == method].groupby("member")["normalized_return"].mean()


def figure(at: AppTest, title: str) -> dict:
    (fig,) = [f for f in charts(at) if f["layout"]["title"]["text"] == title]
    return fig


def layouts(at: AppTest, who: str) -> list[dict]:
    """The worst-members panels of ``who`` ("EvIL seed", "true-reward judge"), in page order."""
    titled = [(f, f["layout"]["title"]["text"]) for f in charts(at)]
    return [f for f, title in titled if title.startswith("member ") and who in title]


def member_of(fig: dict) -> int:
    return int(re.match(r"member (\d+) ", fig["layout"]["title"]["text"]).group(1))


def trace(fig: dict, name: str) -> dict:
    (found,) = [t for t in fig["data"] if t.get("name") == name]
    return found


def test_page_renders_every_section(open_app, family_results):
    at = open_app(family_results, PAGE)
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error and not at.info and not at.warning, (messages(at, "error"), messages(at, "info"))
    for env in ("Gridworld", "Reacher"):
        figure(at, f"{env}: normalised return per member, test family")
    figure(at, "Gridworld: normalised return against wall_density, test family")
    figure(at, "Reacher: normalised return against torque_scale, test family")
    assert len(layouts(at, "EvIL seed 0")) == 4 and len(layouts(at, "true-reward judge")) == 4
    text = "\n".join(messages(at, "markdown"))
    assert "**family-gridworld**" in text and "**family-reacher**" in text
    assert "**C1**" not in text  # only the family claims
    assert any("evil median" in c for c in messages(at, "caption"))  # the claim's evidence


@pytest.mark.parametrize("env", ["gridworld", "reacher"])
def test_box_has_one_trace_per_method_with_a_point_per_member(open_app, family_results, env):
    at = open_app(family_results, PAGE)
    fig = figure(at, f"{env.capitalize()}: normalised return per member, test family")
    assert [t["name"] for t in fig["data"]] == TITLES
    for box, method in zip(fig["data"], ("evil", "bc", "airl", "true_reward"), strict=True):
        expected = means(family_results, env, "test", method)
        y = plotly_array(box["y"])
        members = plotly_array(box["customdata"])[:, 0].astype(int)
        assert box["boxpoints"] == "all" and len(y) == MEMBERS
        assert y == pytest.approx(expected.loc[members].to_numpy())
        # Hover shows the member's parameter value.
        values = family_rows(family_results, env, "test").groupby("member")["value"].first()
        assert plotly_array(box["customdata"])[:, 1] == pytest.approx(values.loc[members].to_numpy())
    # The table beside it: median and IQR over the same per-member means.
    (spread,) = [d.value for d in at.dataframe if "IQR" in d.value.columns and len(d.value) == 4 and
                 d.value["median"].iloc[0] == pytest.approx(np.median(means(family_results, env, "test", "evil")),
                                                            abs=1e-3)]  # fmt: skip
    q1, q3 = np.percentile(means(family_results, env, "test", "bc"), [25, 75])
    assert list(spread["method"]) == TITLES
    assert spread.loc[1, "IQR"] == pytest.approx(q3 - q1, abs=1e-3)


def test_validation_radio_switches_every_section(open_app, family_results):
    at = open_app(family_results, PAGE)
    at.radio(key="fam-gridworld-family").set_value("val").run()
    assert not at.exception
    fig = figure(at, "Gridworld: normalised return per member, validation family")
    y = plotly_array(fig["data"][0]["y"])
    members = plotly_array(fig["data"][0]["customdata"])[:, 0].astype(int)
    assert y == pytest.approx(means(family_results, "gridworld", "val", "evil").loc[members].to_numpy())
    figure(at, "Gridworld: normalised return against wall_density, validation family")
    worst = means(family_results, "gridworld", "val", "evil").sort_values().index[:4]
    assert [member_of(f) for f in layouts(at, "EvIL seed")] == list(worst)
    figure(at, "Reacher: normalised return per member, test family")  # the other env keeps its own choice


@pytest.mark.parametrize(("env", "param", "axis", "reference"), [
    ("gridworld", "wall_density", "linear", "oracle"), ("reacher", "torque_scale", "log", "true-reward judge")
])  # fmt: skip
def test_curve_is_sorted_by_value_with_a_min_max_band(open_app, family_results, env, param, axis, reference):
    at = open_app(family_results, PAGE)
    fig = figure(at, f"{env.capitalize()}: normalised return against {param}, test family")
    assert fig["layout"]["xaxis"]["type"] == axis
    rows = family_rows(family_results, env, "test")
    for method, name in zip(("evil", "bc", "airl", "true_reward"), TITLES, strict=True):
        line = trace(fig, name)
        x, y = plotly_array(line["x"]), plotly_array(line["y"])
        assert len(x) == MEMBERS and (np.diff(x) >= 0).all()
        per_member = rows[rows["method"] == method].groupby("member").agg(
            value=("value", "first"), mean=("normalized_return", "mean"),
            low=("normalized_return", "min"), high=("normalized_return", "max"),
        ).sort_values("value")  # fmt: skip
        assert x == pytest.approx(per_member["value"].to_numpy()) and y == pytest.approx(per_member["mean"].to_numpy())
        bands = [t for t in fig["data"] if t.get("name") == f"{name} min..max"]
        if method == "true_reward":
            assert not bands  # one seed: nothing to spread
        else:
            band = plotly_array(bands[0]["y"])
            assert band == pytest.approx(np.concatenate([per_member["high"], per_member["low"][::-1]]))
    lines = {shape["y0"] for shape in fig["layout"]["shapes"]}
    assert lines == {0, 1}
    assert {a["text"] for a in fig["layout"]["annotations"]} == {"random", reference}


def test_worst_members_are_the_four_lowest_drawn_beside_the_judge(open_app, family_results):
    members = json.loads((family_results / MEMBERS_JSON).read_text())["test"]
    evil = np.load(family_results / EVIL_PATHS)
    judge = np.load(family_results / JUDGE_PATHS)
    at = open_app(family_results, PAGE)
    panels, judges = layouts(at, "EvIL seed 0"), layouts(at, "true-reward judge")
    expected = means(family_results, "gridworld", "test", "evil").sort_values().index[:4]
    assert sorted(expected) == sorted(EVIL_WORST)  # the synthetic data's known failures
    assert [member_of(f) for f in panels] == list(expected) == [member_of(f) for f in judges]
    for fig, paths in ((panels[0], evil), (judges[0], judge)):
        m = member_of(fig)
        walls = np.array([[c == "#" for c in row] for row in members[m]["params"]["walls"]], dtype=int)
        assert (plotly_array(fig["data"][0]["z"]) == walls).all()
        agent = paths["test_seed0_agent"][m]
        agent = agent[(agent >= 0).all(axis=1)]
        path = trace(fig, "agent")
        assert (plotly_array(path["x"]) == agent[:, 1]).all() and (plotly_array(path["y"]) == agent[:, 0]).all()
        goals = trace(fig, "goal")
        assert list(goals["text"]) == ["1", "2"]
        assert (plotly_array(goals["y"]) == paths["test_seed0_goals"][m][:, 0]).all()
    score = family_rows(family_results, "gridworld", "test").query("method == 'evil' and seed == 0")
    first = score.set_index("member").loc[expected[0], "normalized_return"]
    assert f"EvIL seed 0, {first:.2f} (mean {means(family_results, 'gridworld', 'test', 'evil')[expected[0]]:.2f})" \
        in panels[0]["layout"]["title"]["text"]  # fmt: skip

    # Another seed draws that seed's path; another method its own worst members.
    at.selectbox(key="fam-worst-seed").set_value(2).run()
    fig = layouts(at, "EvIL seed 2")[0]
    assert (plotly_array(trace(fig, "agent")["x"])[:3] == evil["test_seed2_agent"][member_of(fig)][:3, 1]).all()
    at.selectbox(key="fam-worst-method").set_value("bc").run()
    bc = means(family_results, "gridworld", "test", "bc").sort_values().index[:4]
    assert [member_of(f) for f in layouts(at, "BC seed")] == list(bc)


def test_member_means_and_worst_members_by_hand():
    rows = pd.DataFrame({
        "method": ["evil"] * 6 + ["true_reward"] * 3, "member": [0, 0, 1, 1, 2, 2, 0, 1, 2],
        "seed": [0, 1] * 3 + [0, 0, 0], "value": [0.3, 0.3, 0.1, 0.1, 0.2, 0.2, 0.3, 0.1, 0.2],
        "normalized_return": [0.25, 0.75, 0.875, 0.625, 0.5, 0.5, 1.0, 0.9, 0.8],  # exact in binary: real ties
    })  # fmt: skip
    table = fp.member_means(rows)
    assert list(table["method"]) == ["evil"] * 3 + ["true_reward"] * 3
    evil = table[table["method"] == "evil"]
    assert list(evil["member"]) == [1, 2, 0]  # sorted by value
    assert list(evil["mean"]) == [0.75, 0.5, 0.5] and list(evil["low"]) == [0.625, 0.5, 0.25]
    assert list(evil["seeds"]) == [2, 2, 2]
    assert list(fp.worst_members(table, "evil", 2)["member"]) == [0, 2]  # a tie goes to the lower id
    spread = fp.spread_table(table)
    assert spread.loc[0, "median"] == 0.5 and spread.loc[0, "IQR"] == pytest.approx(0.125)


def test_results_without_family_rows_warn_naming_summary(open_app, complete_results):
    # Results from before the family stages, whatever complete_results holds: no "family" rows, files or claims.
    file = complete_results / "summary.json"
    file.write_text(json.dumps({k: v for k, v in json.loads(file.read_text()).items() if k != "family"}))
    claims = json.loads((complete_results / "claims.json").read_text())
    claims["claims"] = [c for c in claims["claims"] if not c["id"].startswith("family-")]
    (complete_results / "claims.json").write_text(json.dumps(claims))
    for folder in ("family", "transfer_family"):
        shutil.rmtree(complete_results / folder, ignore_errors=True)
    at = open_app(complete_results, PAGE)
    assert not at.exception and not at.error and not at.info
    (warning,) = messages(at, "warning")
    assert str(complete_results / "summary.json") in warning and "dvc repro family transfer_family report" in warning
    assert not charts(at)
    assert any("no family claims" in c for c in messages(at, "caption"))


def test_empty_results_say_what_to_run(open_app, empty_results):
    at = open_app(empty_results, PAGE)
    assert not at.exception and not at.error
    infos = messages(at, "info")
    assert any("summary.json" in t for t in infos) and all("dvc repro" in t for t in infos), infos


def test_missing_members_json_is_named_and_the_spread_still_draws(open_app, family_results):
    (family_results / MEMBERS_JSON).unlink()
    at = open_app(family_results, PAGE)
    assert not at.exception and not at.error
    (info,) = messages(at, "info")
    assert MEMBERS_JSON in info and "dvc repro family@gridworld" in info
    figure(at, "Gridworld: normalised return per member, test family")
    fig = figure(at, "Gridworld: normalised return against wall_density, test family")
    assert "reference" in {a["text"] for a in fig["layout"]["annotations"]}
    assert not layouts(at, "")  # no layouts to draw without members.json


@pytest.mark.parametrize(
    ("path", "command"),
    [(EVIL_PATHS, "dvc repro transfer_family@gridworld-evil"), (JUDGE_PATHS, "dvc repro family@gridworld")],
)
def test_missing_paths_are_named_and_the_other_side_still_draws(open_app, family_results, path, command):
    (family_results / path).unlink()
    at = open_app(family_results, PAGE)
    assert not at.exception and not at.error
    (info,) = messages(at, "info")
    assert path in info and command in info
    drawn, gone = ("true-reward judge", "EvIL seed") if path == EVIL_PATHS else ("EvIL seed", "true-reward judge")
    assert len(layouts(at, drawn)) == 4 and not layouts(at, gone)


def _rewrite_npz(file: Path, edit) -> None:
    arrays = dict(np.load(file))
    edit(arrays)
    np.savez(file, **arrays)


def _set(key: str, value):
    return lambda arrays: arrays.__setitem__(key, value(arrays[key]))


@pytest.mark.parametrize(
    ("path", "edit", "reason"),
    [
        (EVIL_PATHS, _set("test_seed0_agent", lambda a: np.zeros((*a.shape[:2], 3), np.int32)),
         "test_seed0_agent has shape"),
        (EVIL_PATHS, _set("test_seed0_goals", lambda a: a[:, :1]), "test_seed0_goals has shape"),
        (EVIL_PATHS, lambda arrays: arrays.update({k: v[:-1] for k, v in arrays.items() if k.startswith("test_")}),
         "has 15 members, members.json 16"),
        (EVIL_PATHS, _set("test_seed0_agent", lambda a: a.astype(np.float32)), "test_seed0_agent has dtype float32"),
        (EVIL_PATHS, _set("test_seed0_agent", lambda a: a + 7), "outside the 5x5 grid"),
        (JUDGE_PATHS, lambda arrays: arrays.pop("test_seed0_goals"), "lacks array 'test_seed0_goals'"),
    ],
)  # fmt: skip
def test_damaged_paths_are_named(open_app, family_results, path, edit, reason):
    _rewrite_npz(family_results / path, edit)
    at = open_app(family_results, PAGE)
    assert not at.exception
    (error,) = messages(at, "error")
    assert path in error and reason in error, error
    figure(at, "Gridworld: normalised return per member, test family")  # the rest still draws


def _edit_members(doc: dict) -> None:
    doc["test"][3]["params"]["walls"][1] = "..#"


@pytest.mark.parametrize(
    ("path", "edit", "reason"),
    [
        (MEMBERS_JSON, lambda text: text[:-40], "not valid JSON"),
        (MEMBERS_JSON, lambda text: json.dumps({**json.loads(text), "reference": "expert"}), '"reference" is'),
        (MEMBERS_JSON, lambda text: json.dumps((d := json.loads(text), _edit_members(d))[0]),
         "test[3].params.walls should be rows of equal length"),
        ("summary.json", lambda text: text.replace('"member": 4,', '"member": "four",', 1),
         ".member should be an integer"),
        ("summary.json", lambda text: json.dumps({**(d := json.loads(text)), "family": d["family"] + d["family"][-1:]}),
         "hold true_reward member 15 seed 0 more than once"),
    ],
)  # fmt: skip
def test_damaged_json_is_named(open_app, family_results, path, edit, reason):
    file = family_results / path
    file.write_text(edit(file.read_text()))
    at = open_app(family_results, PAGE)
    assert not at.exception
    (error,) = messages(at, "error")
    assert path in error and reason in error, error
