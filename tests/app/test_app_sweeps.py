"""The Sweeps page on real `dvc exp` experiments: a minimal DVC project laid out like this repository
(tests/app/synthetic_sweeps.py: the page reads it through DVC and git exactly as it reads this repository),
and at the end the acceptance run on a copy of this repository: a queued two-point sweep of `experts@cartpole` at
scale=smoke."""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pandas as pd
import pytest
from smoke_copy import sh as stage_sh
from smoke_copy import smoke_copy
from synthetic_sweeps import dvc, expected_value, init_project, sh
from test_app_pages import SWEEPS, charts, messages, plotly_array

from app import sweep_stats, sweeps

PARAM = "evil.gridworld.sigma"
TEST_GROUP = ("online", "gridworld", "evil", "", "test")
SEEDS = (0, 1, 2)


def runs_table(at):
    (table,) = [d.value for d in at.dataframe if "experiment" in d.value.columns]
    return table


def figure(at) -> dict:
    (fig,) = [f for f in charts(at) if "against" in f["layout"]["title"]["text"]]
    return fig


def mean_line(fig: dict) -> dict:
    (line,) = [t for t in fig["data"] if t["mode"] == "lines+markers"]
    return line


def test_sweeps_page_lists_both_experiments_with_their_differing_param(open_app, complete_results, sweep_repo):
    at = open_app(complete_results, SWEEPS)
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error and not at.info, messages(at, "error") + messages(at, "info")
    table = runs_table(at).set_index("experiment")
    assert {"sigma-0.03", "sigma-0.3", "master (baseline)"} == set(table.index)
    assert table.loc["sigma-0.03", f"param {PARAM}"] == "0.03" and table.loc["sigma-0.3", f"param {PARAM}"] == "0.3"
    assert "param evil.gridworld.population" not in table.columns  # the same in every run: not a changed param
    assert table.loc["sigma-0.3", "online/gridworld-evil:test.normalized_return"] == pytest.approx(0.61)
    assert set(table["state"]) == {"done"}

    at.selectbox(key="sw-group").set_value(TEST_GROUP).run()
    assert at.selectbox(key="sw-param").value == PARAM
    line = mean_line(figure(at))
    assert plotly_array(line["x"]).tolist() == [0.03, 0.1, 0.3]  # the baseline's 0.1 between the experiments
    for i, sigma in enumerate((0.03, 0.1, 0.3)):
        values = [expected_value(sigma, seed) for seed in SEEDS]
        assert plotly_array(line["y"])[i] == pytest.approx(np.mean(values))
        se = np.std(values, ddof=1) / np.sqrt(len(values))
        assert plotly_array(line["error_y"]["array"])[i] == pytest.approx(se)
    dots = [t for t in figure(at)["data"] if t["mode"] == "markers"]
    assert len(plotly_array(dots[0]["y"])) == 9  # every seed of every run drawn

    at.checkbox(key="sw-baselines").set_value(False).run()
    assert plotly_array(mean_line(figure(at))["x"]).tolist() == [0.03, 0.3]


def test_a_queued_sweep_is_comparable_without_an_extra_step(open_app, complete_results, tmp_path, monkeypatch):
    repo = init_project(tmp_path / "repo")
    sh(dvc("exp", "run", "--queue", "-S", f"{PARAM}=0.05,0.5"), repo)
    monkeypatch.setenv("EVIL_REPO", str(repo))
    at = open_app(complete_results, SWEEPS)
    assert list(runs_table(at)["state"]).count("queued") == 2
    assert any("Nothing to plot" in m for m in messages(at, "info"))  # the baseline never ran: no rows yet

    sh(dvc("exp", "run", "--run-all"), repo, timeout=600)  # what `dvc queue start` does, waiting until done
    at = open_app(complete_results, SWEEPS)
    table = runs_table(at)
    experiments = table[table["experiment"] != "master (baseline)"]
    assert sorted(experiments[f"param {PARAM}"]) == ["0.05", "0.5"] and set(experiments["state"]) == {"done"}
    at.selectbox(key="sw-group").set_value(TEST_GROUP).run()
    line = mean_line(figure(at))
    assert plotly_array(line["x"]).tolist() == [0.05, 0.5]
    assert plotly_array(line["y"])[1] == pytest.approx(np.mean([expected_value(0.5, s) for s in SEEDS]))


def test_no_experiments_says_so_and_how_to_make_some(open_app, complete_results, tmp_path, monkeypatch):
    monkeypatch.setenv("EVIL_REPO", str(init_project(tmp_path / "repo")))
    at = open_app(complete_results, SWEEPS)
    assert not at.exception and not at.error
    (first, *_) = messages(at, "info")
    assert "no `dvc exp` experiments" in first and "dvc exp run --queue -S" in first and "dvc queue start" in first
    assert list(runs_table(at)["experiment"]) == ["master (baseline)"]


@pytest.mark.parametrize(
    ("kind", "reason"),
    [("plain folder", "not a DVC repository"), ("file", "not a folder"), ("dvc, no git", "not a git repository")],
)
def test_not_a_dvc_repository_is_named(open_app, complete_results, tmp_path, monkeypatch, kind, reason):
    target = tmp_path / "elsewhere"
    if kind == "file":
        target.write_text("x")
    else:
        (target / ".dvc").mkdir(parents=True) if kind == "dvc, no git" else target.mkdir()
    monkeypatch.setenv("EVIL_REPO", str(target))
    at = open_app(complete_results, SWEEPS)
    assert not at.exception
    (error,) = messages(at, "error")
    assert str(target) in error and reason in error and "EVIL_REPO" in error


def test_a_broken_results_file_in_one_experiment_is_named(open_app, complete_results, tmp_path, monkeypatch):
    repo = init_project(tmp_path / "repo")
    sh(dvc("exp", "run", "-q", "-n", "good", "-S", f"{PARAM}=0.2"), repo)
    stage = repo / "make_results.py"
    stage.write_text(stage.read_text() + '\n(out / "summary_rows.json").write_text("{")  # cut short\n')
    sh(dvc("exp", "run", "-q", "-n", "broken", "-S", f"{PARAM}=0.4"), repo)
    monkeypatch.setenv("EVIL_REPO", str(repo))
    at = open_app(complete_results, SWEEPS)
    assert not at.exception and not at.error
    (warning,) = [w for w in messages(at, "warning") if w.startswith("broken:")]
    assert "results/online/gridworld-evil/summary_rows.json" in warning and "not valid JSON" in warning
    at.selectbox(key="sw-group").set_value(TEST_GROUP).run()
    assert plotly_array(mean_line(figure(at))["x"]).tolist() == [0.2]  # the good experiment still drawn


def _run(name: str, rev: str, **params) -> sweeps.Run:
    return sweeps.Run(name, rev, "base", "experiment", "done", None, params)


def _rows(values: dict[int, float]) -> pd.DataFrame:
    stage, env, method, variant, dynamics = TEST_GROUP
    return pd.DataFrame(
        [{"stage": stage, "env": env, "method": method, "variant": variant, "dynamics": dynamics, "seed": s,
          "normalized_return": v} for s, v in values.items()]
    )  # fmt: skip


def test_seed_sweep_pools_into_error_bars_and_a_second_param_splits_series():
    # sigma x population x seeds=[0],[1]: per (population, sigma) two runs, one seed each, pooled into n = 2.
    runs, rows = [], {}
    for population in (4, 8):
        for sigma in (0.1, 0.3):
            for seed in (0, 1):
                run = _run(f"p{population}-s{sigma}-{seed}", f"r{len(runs)}", sigma=sigma, population=population,
                           seeds=[seed])  # fmt: skip
                runs.append(run)
                rows[run.rev] = _rows({seed: population + sigma + seed})
    changed = sweeps.changed_params(runs)
    assert changed == ["sigma", "population", "seeds"]
    points = sweep_stats.sweep_points(runs, rows, "sigma", changed, TEST_GROUP, "normalized_return")
    assert list(points["series"]) == ["population=4"] * 2 + ["population=8"] * 2
    assert list(points["n"]) == [2, 2, 2, 2] and list(points["x"]) == [0.1, 0.3, 0.1, 0.3]
    assert points["mean"].tolist() == pytest.approx([4.6, 4.8, 8.6, 8.8])
    assert points["se"].tolist() == pytest.approx([0.5] * 4)  # values v and v + 1: sd 0.707, se 0.5
    # A list-valued param is a category, not a number.
    by_seeds = sweep_stats.sweep_points(runs, rows, "seeds", changed, TEST_GROUP, "normalized_return")
    assert not sweep_stats.numeric_axis(by_seeds) and set(by_seeds["x_text"]) == {"[0]", "[1]"}


# ------------------------------------------------------------------------------------ acceptance (real pipeline)


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_a_queued_real_sweep_runs_and_the_sweeps_page_compares_it(open_app, complete_results, tmp_path, monkeypatch):
    """`dvc exp run --queue experts@cartpole -S envs.cartpole.test_gravity=12.0,14.0` at scale=smoke in a git copy
    of this repository, run by `dvc queue start`, found on the Sweeps page with the param that differs and the
    expert's test-dynamics return (the dynamics that param sets) drawn against it."""
    repo = smoke_copy(tmp_path / "repo")
    # The stages read the suite's compilation cache (tests/conftest.py; dvc passes the environment on).
    stage_sh(dvc("exp", "run", "--queue", "experts@cartpole", "-S", "envs.cartpole.test_gravity=12.0,14.0"), repo)
    stage_sh(dvc("queue", "start", "-j", "1"), repo)  # its worker, and so the stages, get the smoke stage env
    deadline = time.time() + 1200
    while time.time() < deadline:
        status = sh(dvc("queue", "status"), repo)
        if "Queued" not in status and "Running" not in status:
            break
        time.sleep(5)
    assert status.count("Success") == 2, status
    monkeypatch.setenv("EVIL_REPO", str(repo))
    at = open_app(complete_results, SWEEPS)
    assert not at.exception and not at.error, messages(at, "error")
    table = runs_table(at)
    runs = table[table["experiment"] != "master (baseline)"]
    assert sorted(runs["param envs.cartpole.test_gravity"]) == ["12.0", "14.0"] and set(runs["state"]) == {"done"}
    assert "param seeds" not in table.columns  # the same in every run: not a changed param
    at.selectbox(key="sw-group").set_value(("experts", "cartpole", "expert", "", "test")).run()
    assert at.selectbox(key="sw-param").value == "envs.cartpole.test_gravity"
    line = mean_line(figure(at))
    assert plotly_array(line["x"]).tolist() == [12.0, 14.0] and np.isfinite(plotly_array(line["y"])).all()
    out = subprocess.run(["git", "-C", str(repo), "for-each-ref", "refs/exps"], capture_output=True, text=True)
    assert len(out.stdout.splitlines()) == 2, out.stdout
