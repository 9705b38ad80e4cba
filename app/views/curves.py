"""Training curves: EvIL vs BC vs AIRL during training (online/<env>-<method>/curves.csv), per environment, and
their final numbers on the train, validation and test dynamics (summary.json).

Honest axes: the chart that mixes methods uses environment steps (the one axis that means the same for all);
each method's own curve (EvIL per generation, BC per epoch, AIRL per iteration) has its own chart, labelled with
what its `cross_entropy` column is (EvIL: its fitness on the training demos, beside the same agent's cross-entropy on
the held-out demos where the run recorded it; BC: a held-out validation loss)."""

import pandas as pd
import streamlit as st

from app import curve_files, data, plots, seed_view, series, tables

TABLE_METRICS = {"normalized_return": "normalized return", "return": "return", "cross_entropy": "cross-entropy"}
BOUND = "true reward at the same k (bound)"
NULL = "null reward R = 0 at the same k"
EVIL_FITNESS = "EvIL (learned reward): fitness on the training demos"
EVIL_HELDOUT = "EvIL (learned reward): the same agent on held-out demos"
HELDOUT_LINES = {  # curves.csv column -> line, for the held-out chart
    "heldout_cross_entropy": EVIL_HELDOUT,
    "true_heldout_ce": BOUND,
    "null_heldout_ce": NULL,
}
SMOOTHING = (1, 3, 5, 9, 15, 25, 51)

st.title("Training curves")
st.caption(
    "EvIL, BC and AIRL while they train on the train dynamics: mean over seeds, shaded ± standard error; points "
    "where a value is missing (NaN) are left out and the line bridges them. Final numbers on the train, the "
    "validation (where every choice is made) and the test (reported only) dynamics below."
)
window = st.select_slider(
    "Smoothing: centred rolling mean over this many points (1 = none)", SMOOTHING, value=1, key="curves-smooth"
)
COLOURS = {data.METHOD_TITLES[m]: c for m, c in plots.METHOD_COLOURS.items()}


def line(frame: pd.DataFrame, metric: str, x: str = "step") -> pd.DataFrame:
    return series.smooth(curve_files.curve_stats(frame, metric, x), window)


def shared_section(env: str, curves: dict[str, pd.DataFrame]) -> None:
    """True return of every method that acts in the environment, against environment steps."""
    lines, absent, seeds = {}, [], []
    for method, frame in curves.items():
        title = data.METHOD_TITLES[method]
        has_steps = frame["env_steps"].fillna(0).any()
        stats = line(frame, "true_return", "env_steps") if has_steps else pd.DataFrame()
        if stats.empty:
            absent.append(title)
        else:
            lines[title] = stats
            seeds.append(f"{title}: {series.seed_coverage(frame, 'true_return', series.NATIVE_STEP[method])}")
    fig = plots.band_figure(
        lines, COLOURS, f"{data.ENV_TITLES[env]}: true return against environment steps", "environment steps",
        "true return (episode return under the true reward)",
    )  # fmt: skip
    st.plotly_chart(fig, width="stretch", key=f"curves-{env}-shared")
    note = f" {', '.join(absent)}: no true return during training (BC never acts in the environment)." if absent else ""
    st.caption("Seeds: " + "; ".join(seeds) + "." + note)


def own_axis_section(env: str, curves: dict[str, pd.DataFrame]) -> None:
    """Each method's cross-entropy column (or, where it has none, its return) against its native step."""
    charts, seeds = [], []
    for method, frame in curves.items():
        title, step = data.METHOD_TITLES[method], series.NATIVE_STEP[method]
        metric = "cross_entropy" if frame["cross_entropy"].notna().any() else "true_return"
        name = f"{title}: {series.CE_MEANING[method]}" if metric == "cross_entropy" else f"{title}: true return"
        y_title = "cross-entropy (nats)" if metric == "cross_entropy" else "true return"
        fig_title = f"{data.ENV_TITLES[env]}: {title} per {step}"
        lines, colours, dashed = {name: line(frame, metric)}, {name: COLOURS[title]}, ()
        if metric == "cross_entropy" and frame.get("heldout_cross_entropy", pd.Series(dtype=float)).notna().any():
            held = f"{title}: {series.HELDOUT_MEANING[method]}"  # the same quantity off the fit, beside it
            lines[held], colours[held], dashed = line(frame, "heldout_cross_entropy"), COLOURS[title], (held,)
        fig = plots.band_figure(lines, colours, fig_title, step, y_title, dashed=dashed)
        charts.append((method, fig))
        seeds.append(f"{title}: {series.seed_coverage(frame, metric, step)}")
    for column, (method, fig) in zip(st.columns(len(charts)), charts, strict=True):
        with column:
            st.plotly_chart(fig, width="stretch", key=f"curves-{env}-{method}")
    st.caption(series.CE_UNITS + " Seeds: " + "; ".join(seeds) + ".")


def curves_section(env: str) -> dict[str, pd.DataFrame]:
    curves = {}
    for method in data.ONLINE_METHODS:
        with data.show_problems():
            curves[method] = curve_files.load_training_curves(env, method)
    if not curves:
        return curves
    st.subheader("Methods together", anchor=f"{env}-together")
    shared_section(env, curves)
    st.subheader("Each method on its own axis", anchor=f"{env}-own-axis")
    own_axis_section(env, curves)
    if "evil" in curves:
        diagnostics_section(env, curves["evil"])
    return curves


def diagnostics_section(env: str, frame: pd.DataFrame) -> None:
    charts = []
    x_title = "generation"
    if "true_fitness" in frame.columns:
        lines = {EVIL_FITNESS: line(frame, "cross_entropy")}
        lines[BOUND] = line(frame, "true_fitness")
        dashed = (BOUND,)
        if "null_fitness" in frame.columns:
            lines[NULL] = line(frame, "null_fitness")
            dashed = (BOUND, NULL)
        colours = {EVIL_FITNESS: plots.METHOD_COLOURS["evil"], NULL: plots.NULL_COLOUR}
        title = f"{data.ENV_TITLES[env]}: EvIL fitness and its bound"
        y_title = "cross-entropy on the training demos (nats)"
        charts.append((plots.band_figure(lines, colours, title, x_title, y_title, dashed=dashed), "ce"))
    held = {name: column for column, name in HELDOUT_LINES.items() if column in frame.columns}
    if EVIL_HELDOUT in held and frame[held[EVIL_HELDOUT]].notna().any():
        lines = {name: line(frame, column) for name, column in held.items()}
        colours = {EVIL_HELDOUT: plots.METHOD_COLOURS["evil"], NULL: plots.NULL_COLOUR}
        title = f"{data.ENV_TITLES[env]}: EvIL on held-out demos and its bound"
        y_title = "cross-entropy on the held-out demos (nats)"
        dashed = tuple(n for n in (BOUND, NULL) if n in lines)
        charts.append((plots.band_figure(lines, colours, title, x_title, y_title, dashed=dashed), "heldout"))
    if "k" in frame.columns:
        lines = {"k": line(frame, "k")}
        title = f"{data.ENV_TITLES[env]}: EvIL inner-loop length"
        charts.append((plots.band_figure(lines, {"k": plots.METHOD_COLOURS["evil"]}, title, x_title, "steps k"), "k"))
    if "nonfinite_members" in frame.columns:
        lines = {"non-finite members": curve_files.curve_stats(frame, "nonfinite_members")}
        title = f"{data.ENV_TITLES[env]}: EvIL members with a non-finite fitness"
        colours = {"non-finite members": plots.NULL_COLOUR}
        charts.append((plots.band_figure(lines, colours, title, x_title, "members per generation"), "nonfinite"))
    if not charts:
        return
    st.subheader("EvIL diagnostics")
    for column, (fig, name) in zip(st.columns(len(charts)), charts, strict=True):
        with column:
            st.plotly_chart(fig, width="stretch", key=f"diag-{env}-{name}")
    st.caption(
        "EvIL's fitness is the cross-entropy (nats) on the training demonstrations of a policy trained for k "
        "inner-loop steps on the learned reward (lower is better); the dashed bound is the same with the true "
        "reward in its place, and the null line with R = 0. Where the bound is not clearly below the null line, "
        "the fitness cannot lead the search to the true reward at this k. The held-out chart (if recorded) is the "
        "same three agents' cross-entropy on the judge's held-out demonstrations, which nothing selects on: a "
        "fitness that falls while it rises is fitting the training demos. Non-finite members (if recorded): "
        "population members whose fitness was NaN or infinite in that generation (never smoothed)."
    )


def final_section(env: str, rows: pd.DataFrame) -> None:
    table = tables.final_numbers(rows, env)
    if table.empty:
        path = data.results_dir() / "summary.json"
        st.info(f"`{path}` has no online, transfer or expert rows for {env} yet. Fill it with `{data.REPRO_ALL}`.")
        return
    shown = pd.DataFrame(
        {
            "method": table["method"].map(lambda m: data.METHOD_TITLES.get(m, m)),
            "dynamics": table["dynamics"].map(data.dynamics_title),
            "stage": table["stage"],
        }
    )
    if (table["variant"] != "").any():
        shown["variant"] = table["variant"]
    shown["seeds"] = table["seeds"]
    for metric, title in TABLE_METRICS.items():
        means, ses = table[f"{metric}_mean"], table[f"{metric}_se"]
        shown[title] = [tables.format_mean_se(m, s) for m, s in zip(means, ses, strict=True)]
    st.dataframe(shown, hide_index=True, width="stretch")
    st.caption(
        "Mean ± standard error over seeds. Train dynamics: the online stage's rows; validation dynamics (where "
        "every hyperparameter choice is made) and test dynamics (reported only): the transfer stage's; expert and "
        "random: the experts stage's references. Normalized return: 0 = random policy, 1 = expert. Cross-entropy: "
        "the judged policy's on held-out demonstrations, in nats (continuous actions: can be negative)."
    )


def summary_rows() -> pd.DataFrame | None:
    """summary.json's rows for the per-seed table, or None (the final-numbers section names the problem)."""
    try:
        return data.load_summary()[0]
    except data.ResultsProblem:
        return None


online = data.online_dir()

for tab, env in zip(st.tabs([data.ENV_TITLES[e] for e in data.ONLINE_ENVS]), data.ONLINE_ENVS, strict=True):
    with tab:
        curves = {}
        if online.is_dir():
            curves = curves_section(env)
        else:
            st.info(f"`{online}` is missing. Train EvIL, BC and AIRL with `{data.REPRO_ONLINE}`.")
        st.subheader("Final numbers")
        with data.show_problems():
            final_section(env, data.load_summary()[0])
        if curves:
            seed_view.seed_section(env, curves, summary_rows())
