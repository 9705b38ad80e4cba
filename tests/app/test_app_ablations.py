"""The Ablations page (issue 16): every setting beside the reference with mean ± se over seeds, the fitness curves
beside the true and the null reward's, the ES-gradient cosine beside its chance band, shaped beside unshaped, the
ablation and shaping claims; what it says about missing or damaged files; and its readers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from synthetic_ablate import SETTINGS, SIGNAL_DIM, write_ablate_results
from test_app_pages import charts, messages, plotly_array

from app import ablate_files as af
from app import ablate_plots as ap
from app.data import MalformedResult, MissingResult

PAGE = "views/ablations.py"
CLAIMS = [
    {"id": "ablate-distill-beats-l1", "text": "Distillation beats L1.", "verdict": "holds", "evidence": "0.8 vs 0.5"},
    {"id": "shaping-cuts-steps", "text": "Shaping cuts steps.", "verdict": "does not hold", "evidence": "ratio 1.1"},
    {"id": "online-gridworld-return", "text": "Not an ablation claim.", "verdict": "holds", "evidence": ""},
]


def _results(tmp_path, with_claims: bool = True):
    root = write_ablate_results(tmp_path / "results")
    (root / "summary.json").write_text(json.dumps({"schema": 1, "rows": [], "recovery": []}))
    claims = CLAIMS if with_claims else []
    (root / "claims.json").write_text(json.dumps({"schema": 1, "claims": claims}))
    return root


def _mean_se(values) -> tuple[float, float]:
    x = np.asarray(values, dtype=float)
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x)))


def _figure(at, start: str) -> dict:
    (fig,) = [f for f in charts(at) if f["layout"]["title"]["text"].startswith(start)]
    return fig


def test_every_setting_stands_beside_the_reference(tmp_path, open_app):
    root = _results(tmp_path)
    at = open_app(root, PAGE)
    assert not at.exception, [e.value for e in at.exception]
    assert not messages(at, "error") and not messages(at, "info"), messages(at, "error") + messages(at, "info")

    # (a) one table per group, the reference (marked) first in each; mean ± se over seeds as in metrics.json.
    tables = [d.value for d in at.dataframe if "role" in d.value.columns]
    assert len(tables) == 3  # regulariser, schedule, warm_start
    for table in tables:
        assert table["setting"].iloc[0] == f"{ap.REFERENCE_MARK}reference"
    (regulariser,) = [t for t in tables if "l1-1e-3" in set(t["setting"])]
    assert list(regulariser["setting"]) == [f"{ap.REFERENCE_MARK}reference", "l1-1e-3", "neither"]
    doc = json.loads((root / "ablate" / "l1-1e-3" / "metrics.json").read_text())
    row = regulariser[regulariser["setting"] == "l1-1e-3"].iloc[0]
    for dyn, title in (("train", "train"), ("val", "validation"), ("test", "test")):
        for key, name in (("normalized_return", "normalised return"), ("cross_entropy", "cross-entropy")):
            mean, se = _mean_se([doc[f"seed{s}"][dyn][key] for s in (0, 1, 2)])
            assert row[f"{name} ({title})"] == f"{mean:.4g} ± {se:.2g}"
    assert row["role"] == "l1" and row["seeds"] == 3 and row["PPO updates"] == 1200
    (schedule,) = [t for t in tables if "full" in set(t["setting"])]
    full = schedule[schedule["setting"] == "full"].iloc[0]
    assert full["over budget"].endswith("over budget") and full["× reference"] == 2.5
    assert schedule.iloc[0]["over budget"] == ""

    bars = _figure(at, "Regulariser: final normalised return")
    assert [t["name"] for t in bars["data"]] == ["train", "validation", "test"]
    test = bars["data"][2]
    assert list(test["x"]) == [f"{ap.REFERENCE_MARK}reference", "l1-1e-3", "neither"]
    mean, se = _mean_se([doc[f"seed{s}"]["test"]["normalized_return"] for s in (0, 1, 2)])
    np.testing.assert_allclose(plotly_array(test["y"])[1], mean)
    np.testing.assert_allclose(plotly_array(test["error_y"]["array"])[1], se)

    # (b) the ES mean's fitness beside the true and the null reward's, for the reference and one other setting.
    fitness = _figure(at, "Fitness over training")
    names = {t["name"] for t in fitness["data"]}
    for what in ("ES mean", "true reward", "null reward"):
        assert f"{ap.REFERENCE_MARK}reference: {what}" in names
        assert f"l1-1e-3: {what}" in names
    assert _figure(at, "Members' spread") and _figure(at, "Margin over the null reward")

    # (c) the ES-gradient cosine against k, one line per population, beside the chance band ±1/sqrt(dim).
    signal = _figure(at, "ES-gradient signal")
    (band,) = [t for t in signal["data"] if t["name"].startswith("chance")]
    chance = 1 / math.sqrt(SIGNAL_DIM)
    np.testing.assert_allclose(sorted(set(plotly_array(band["y"]))), [-chance, chance])
    assert band["fill"] == "toself"
    assert {t["name"] for t in signal["data"] if t.get("mode") == "lines+markers"} == {"population 16", "population 64"}

    # (d) shaped beside unshaped per target and dynamics, the threshold drawn, steps to it per seed.
    shaping = [f for f in charts(at) if "with and without Φ" in f["layout"]["title"]["text"]]
    assert len(shaping) == 4  # 2 targets x (train, test)
    fig = shaping[0]
    assert {"unshaped (Φ = 0)", "shaped (evolved Φ)"} <= {t["name"] for t in fig["data"]}
    assert any(s.get("y0") == 0.9 and s.get("y1") == 0.9 for s in fig["layout"]["shapes"])
    steps = [d.value for d in at.dataframe if "ratio (shaped / unshaped)" in d.value.columns]
    assert len(steps) == 2 and len(steps[0]) == 6  # 3 seeds x (train, test)
    evil = json.loads((root / "shaping" / "gridworld-evil" / "metrics.json").read_text())
    first = steps[0].iloc[0]
    assert (first["dynamics"], first["seed"]) == ("train", 0)
    assert first["steps to 0.9, shaped"] == f"{evil['seed0']['train']['steps_shaped']:,.0f}"
    never = steps[0][(steps[0]["dynamics"] == "train") & (steps[0]["seed"] == 2)].iloc[0]
    assert never["steps to 0.9, shaped"] == "never" and never["ratio (shaped / unshaped)"] == "—"

    # (e) the ablation and shaping claims only.
    text = "\n".join(messages(at, "markdown"))
    assert "ablate-distill-beats-l1" in text and "shaping-cuts-steps" in text
    assert "online-gridworld-return" not in text


def test_no_files_say_which_stages_to_run(tmp_path, open_app):
    root = tmp_path / "results"
    root.mkdir()
    at = open_app(root, PAGE)
    assert not at.exception, [e.value for e in at.exception]
    assert not messages(at, "error"), messages(at, "error")
    infos = messages(at, "info")
    for command in ("`dvc repro ablate`", "`dvc repro ablate_signal@gridworld`", "`dvc repro shaping`"):
        assert any(command in m for m in infos), (command, infos)
    assert all("dvc repro" in m for m in infos), infos
    assert not charts(at)


def test_damaged_and_missing_files_are_named_and_the_rest_still_shows(tmp_path, open_app):
    root = _results(tmp_path, with_claims=False)
    (root / "ablate" / "reference" / "metrics.json").write_text("{not json")
    (root / "ablate" / "l1-1e-3" / "curves.csv").unlink()
    (root / "shaping" / "gridworld-airl" / "curves.csv").unlink()
    for file in (root / "ablate_signal" / "gridworld").iterdir():
        file.unlink()
    (root / "ablate_signal" / "gridworld").rmdir()
    at = open_app(root, PAGE)
    assert not at.exception, [e.value for e in at.exception]
    errors, infos = messages(at, "error"), messages(at, "info")
    assert any("ablate/reference/metrics.json" in m and "not valid JSON" in m for m in errors), errors
    assert len(errors) == 1, errors
    assert any("ablate/l1-1e-3/curves.csv" in m and "dvc repro ablate@l1-1e-3" in m for m in infos), infos
    assert any("shaping/gridworld-airl/curves.csv" in m and "dvc repro shaping@gridworld-airl" in m for m in infos)
    assert any("dvc repro ablate_signal@gridworld" in m for m in infos), infos
    assert any("No reference setting" in m for m in messages(at, "warning"))
    # The other settings still have their tables, without the reference; the claims say what makes them.
    tables = [d.value for d in at.dataframe if "role" in d.value.columns]
    assert len(tables) == 3 and not any(t["setting"].str.startswith(ap.REFERENCE_MARK).any() for t in tables)
    assert any("no ablation or shaping claims" in m for m in messages(at, "caption"))


# ------------------------------------------------------------------------------------------------ readers


def test_two_modules_parsers_of_one_name_each_read_their_own_files(tmp_path):
    """app/offline_files.py and app/ablate_files.py both define `_parse_curves`: once both are imported (as the
    dashboard imports every page), each reader must still parse with its own (it once read the ablations' curves
    with the offline parser: float seeds)."""
    import importlib

    offline = importlib.reload(importlib.import_module("app.offline_files"))  # registered after ablate_files
    root = write_ablate_results(tmp_path / "results", with_val=False)
    curves = af.load_curves("full", root)
    assert curves["seed"].dtype == np.int64 and "null_fitness" in curves
    assert offline._parse_curves is not af._parse_curves


def test_readers_read_what_the_stages_write(tmp_path):
    root = write_ablate_results(tmp_path / "results", with_val=False)
    assert af.settings(root)[0] == "reference" and set(af.settings(root)) == set(SETTINGS)
    metrics = af.load_metrics("full", root)
    assert metrics["group"] == "schedule" and metrics["over_budget"] is True and metrics["budget"] == "equal"
    assert metrics["roles"]["schedule"] == "full"
    assert set(metrics["judged"]["dynamics"]) == {"train", "test"}  # val optional
    assert len(metrics["judged"]) == 6 and list(metrics["seeds"]["seed"]) == [0, 1, 2]
    curves = af.load_curves("full", root)
    assert curves["seed"].dtype == np.int64 and len(curves) == 3 * 8 and "null_fitness" in curves
    signal = af.load_signal(root=root)
    assert signal["dim"] == SIGNAL_DIM and len(signal["cells"]) == 8
    assert set(af.load_pairs(root=root)["pair"]) == {0, 1, 2, 3}
    assert af.shaping_targets(root) == ["gridworld-evil", "gridworld-airl"]
    shaping = af.load_shaping("gridworld-evil", root)
    assert shaping["threshold"] == 0.9 and len(shaping["steps"]) == 6 and len(shaping["search"]) == 18
    never = shaping["steps"][(shaping["steps"]["seed"] == 2) & (shaping["steps"]["dynamics"] == "train")]
    assert math.isnan(never["steps_shaped"].iloc[0]) and math.isnan(never["ratio"].iloc[0])  # null -> NaN
    assert set(af.load_shaping_curves("gridworld-evil", root)["shaping"]) == {"none", "evolved"}


def test_mean_se_and_stats():
    mean, se, n = ap.mean_se([1.0, 2.0, 3.0, float("nan")])
    assert (mean, n) == (2.0, 3) and se == pytest.approx(1 / math.sqrt(3))
    assert math.isnan(ap.mean_se([1.0])[1]) and ap.mean_se([])[2] == 0


def _write(path, text: str):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("edit", "reason"),
    [
        (lambda d: d.pop("seed0") and d.pop("seed1") and d.pop("seed2"), 'no "seed<s>" entries'),
        (lambda d: d["seed1"].pop("test"), 'seed1 lacks "test"'),
        (lambda d: d["seed0"]["train"].pop("normalized_return"), 'seed0.train lacks "normalized_return"'),
        (lambda d: d["seed0"]["val"].update(cross_entropy="x"), "seed0.val.cross_entropy is 'x'"),
        (lambda d: d.update(over_budget="no"), '"over_budget" is'),
        (lambda d: d.update(planned_updates=1.5), '"planned_updates" is 1.5'),
        (lambda d: d.update(setting="other"), "lies under ablate/reference/"),
    ],
)
def test_a_bad_metrics_file_is_named_with_what_is_wrong(tmp_path, edit, reason):
    root = write_ablate_results(tmp_path / "results")
    file = root / "ablate" / "reference" / "metrics.json"
    doc = json.loads(file.read_text())
    edit(doc)
    file.write_text(json.dumps(doc))
    with pytest.raises(MalformedResult) as caught:
        af.load_metrics("reference", root)
    assert str(file) in caught.value.message and reason in caught.value.message, caught.value.message


def test_bad_signal_shaping_and_curve_files_are_named(tmp_path):
    root = tmp_path / "results"
    with pytest.raises(MissingResult, match="dvc repro ablate_signal@gridworld"):
        af.load_signal(root=root)
    cell = {
        "population": 16,
        "k": 1,
        "pairs": 4,
        "cosine_mean": 1.5,
        "cosine_sd": 0.1,
        "cosine_se": 0.05,
        "norm_mean": 1.0,
        "norm_sd": 0.1,
    }
    _write(af.signal_dir(root=root) / "metrics.json", json.dumps({"env": "gridworld", "dim": 4, "cells": [cell]}))
    with pytest.raises(MalformedResult, match=r"cells\[0\].cosine_mean is 1.5, outside"):
        af.load_signal(root=root)
    _write(
        af.shaping_dir("gridworld-evil", root) / "curves.csv",
        "seed,dynamics,shaping,env_steps,normalized_return\n0,train,maybe,10,0.5\n",
    )
    with pytest.raises(MalformedResult, match="column shaping holds 'maybe'"):
        af.load_shaping_curves("gridworld-evil", root)
    _write(af.shaping_dir("gridworld-evil", root) / "metrics.json", json.dumps({"seed0": {}}))
    with pytest.raises(MalformedResult, match='"threshold" is None'):
        af.load_shaping("gridworld-evil", root)
    _write(af.ablate_dir(root) / "x" / "curves.csv", "seed,step,env_steps,cross_entropy\n0,1,10,1.0\n0,1,20,0.9\n")
    with pytest.raises(MalformedResult, match="seed 0, step 1 more than once"):
        af.load_curves("x", root)
    with pytest.raises(MissingResult, match="dvc repro ablate@x"):
        af.load_metrics("x", root)
