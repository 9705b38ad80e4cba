"""The Offline variants page: the variants side by side, their curves, what each model believes, and what it says
about missing or damaged offline files."""

from __future__ import annotations

import json

import numpy as np
from synthetic_results import write_synthetic_results
from test_app_pages import charts, messages, plotly_array

PAGE = "views/offline.py"


def test_the_variants_stand_side_by_side_with_their_mean_and_se(tmp_path, open_app):
    root = write_synthetic_results(tmp_path / "results")
    at = open_app(root, PAGE)
    assert not messages(at, "error"), messages(at, "error")
    (table,) = [d.value for d in at.dataframe if "normalised return" in d.value.columns]
    rows = [r for r in json.loads((root / "summary.json").read_text())["rows"] if r["stage"] == "offline"]
    for variant in ("2a", "2c"):
        x = np.array([r["normalized_return"] for r in rows if r["variant"] == variant])
        line = table[table["variant"].str.startswith(variant)].iloc[0]
        assert line["normalised return"] == f"{x.mean():.3f} ± {x.std(ddof=1) / np.sqrt(len(x)):.3f}"
        assert line["seeds"] == 3
    (bars,) = [f for f in charts(at) if f["layout"]["title"]["text"].startswith("Normalised return")]
    assert list(bars["data"][0]["x"]) == ["2a", "2c"]
    (curves,) = [f for f in charts(at) if f["layout"]["title"]["text"].startswith("Members' mean fitness")]
    assert {t["name"] for t in curves["data"] if not t["name"].endswith("± se")} == {"2a", "2b", "2c", "2d", "2e", "2f"}
    (beliefs,) = [f for f in charts(at) if "replayed" in f["layout"]["title"]["text"]]
    arrays = np.load(root / "offline" / "2a" / "rollouts.npz")
    believed = [t for t in beliefs["data"] if t["name"] == "the model believes"]
    np.testing.assert_allclose(plotly_array(believed[0]["x"]), arrays["believed"][0, 0, :, 0], rtol=1e-6)
    assert len(believed) == arrays["real"].shape[0]


def test_no_offline_results_say_how_to_make_them(tmp_path, open_app):
    root = write_synthetic_results(tmp_path / "results")
    for variant in ("2a", "2b", "2c", "2d", "2e", "2f", "bc"):
        for file in (root / "offline" / variant).iterdir():
            file.unlink()
        (root / "offline" / variant).rmdir()
    at = open_app(root, PAGE)
    assert any("dvc repro offline" in m for m in messages(at, "info")), messages(at, "info")
    assert not messages(at, "error")


def test_a_damaged_rollouts_file_is_named_and_the_rest_still_shows(tmp_path, open_app):
    root = write_synthetic_results(tmp_path / "results")
    (root / "offline" / "2a" / "rollouts.npz").write_bytes(b"not a zip")
    at = open_app(root, PAGE)
    assert any("offline/2a/rollouts.npz" in m and "not a readable .npz" in m for m in messages(at, "error"))
    assert [d for d in at.dataframe if "normalised return" in d.value.columns]  # the table still renders
