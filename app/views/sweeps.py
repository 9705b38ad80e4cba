"""Sweeps: the `dvc exp` experiments of the repository (app.sweeps), their changed params and metrics, and a
metric of their per-seed results against a param with error bars over seeds."""

import streamlit as st

from app import sweep_stats, sweeps
from app.data import METHOD_TITLES

METRICS = {
    "normalized_return": "normalized return",
    "cross_entropy": "cross-entropy (nats per action)",
    "return": "return",
    "env_steps": "env steps",
    "wall_s": "wall time (s)",
}

st.title("Sweeps")
root = sweeps.repo_dir()
st.caption(
    f"The `dvc exp` experiments of `{root}` (another repository: set `{sweeps.REPO_ENV_VAR}`), beside their "
    "baseline commits. Each experiment's results are read from its own commit, so a sweep queued with "
    "`dvc exp run --queue -S ...` shows up here as each run finishes, with no extra step."
)

left, right = st.columns([3, 1])
with left:
    num = st.number_input("Baseline commits to list (the last n)", min_value=1, max_value=50, value=1, key="sw-num")
with right:
    if st.button("Refresh", key="sw-refresh", help="List the experiments again (they are cached for a minute)."):
        sweeps.clear_cache()

try:
    runs = sweeps.list_runs(root, int(num))
except sweeps.SweepsProblem as exc:
    st.error(exc.message, icon=":material/error:")
    st.stop()

experiments = [r for r in runs if r.kind == "experiment"]
if not experiments:
    st.info(f"`{root}` has no `dvc exp` experiments on its last {int(num)} commit(s). {sweeps.HOW_TO_SWEEP}")

# ---------------------------------------------------------------------------------------- the experiments
changed = sweeps.changed_params(runs)
metrics = sweeps.changed_metrics(runs)
states = {s: sum(r.state == s for r in experiments) for s in ("done", "queued", "running", "failed")}
st.subheader("Experiments")
st.caption(
    f"{len(experiments)} experiment(s) ({', '.join(f'{n} {s}' for s, n in states.items() if n)}) on "
    f"{len(runs) - len(experiments)} baseline commit(s). Params: only those that differ between the rows "
    f"({len(changed)}); DVC metrics: only those that differ ({len(metrics)} of "
    f"{len({k for r in runs for k in r.metrics})})."
)
st.dataframe(sweeps.runs_table(runs, changed, metrics), hide_index=True, key="sw-table")
for run in runs:
    if run.error:
        st.warning(f"{run.label}: {run.error}")

# ---------------------------------------------------------------------------------------- metric vs param
done = [r for r in runs if r.state == "done"]
rows_by_rev = {}
for run in done:
    frame, problem = sweeps.run_rows(run, root)
    rows_by_rev[run.rev] = frame
    if problem:
        st.warning(f"{run.label}: {problem}", icon=":material/error:")

st.subheader("A metric against a param")
params = [k for k in changed if k not in sweeps.SEED_PARAMS] or changed
groups = sweep_stats.result_groups(rows_by_rev)
if not params or not groups:
    why = "no param differs between the runs" if not params else "no finished run holds result rows"
    st.info(f"Nothing to plot: {why}. {sweeps.HOW_TO_SWEEP}")
    st.stop()

c1, c2, c3 = st.columns(3)
with c1:
    param = st.selectbox("Param (x)", params, key="sw-param")
with c2:
    metric = st.selectbox("Metric (y)", list(METRICS), format_func=METRICS.get, key="sw-metric")
with c3:
    start = sweep_stats.varying_group(done, rows_by_rev, groups, metric)
    group = st.selectbox("Result", groups, index=start, format_func=sweep_stats.group_label, key="sw-group")
include_baselines = st.checkbox("Include the baseline commits", value=True, key="sw-baselines")
log_x = st.checkbox("Log x axis", value=False, key="sw-logx")

shown = [r for r in done if include_baselines or r.kind == "experiment"]
points = sweep_stats.sweep_points(shown, rows_by_rev, param, changed, group, metric)
if points.empty:
    st.info(f"No finished run has a finite {METRICS[metric]} for {sweep_stats.group_label(group)}.")
    st.stop()
title = f"{METHOD_TITLES.get(group[2], group[2])} {METRICS[metric]} against {param}"
fig = sweep_stats.sweep_figure(points, param, METRICS[metric], title)
if log_x and sweep_stats.numeric_axis(points):
    fig.update_xaxes(type="log")
st.plotly_chart(fig, width="stretch", key="sw-figure")
st.caption(
    f"{sweep_stats.group_label(group)}: mean ± standard error over the seeds of every run at each value of "
    f"`{param}` (dots: each seed; n: seeds pooled, no bar where n = 1). A line per setting of the other changed "
    f"params{' (seed params pool into the error bars)' if any(k in changed for k in sweeps.SEED_PARAMS) else ''}."
)
table = points[["series", "x_text", "mean", "se", "n", "seeds", "runs"]].rename(columns={"x_text": f"x: {param}"})
st.dataframe(table, hide_index=True, key="sw-points")
