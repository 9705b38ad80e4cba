"""Training curves: EvIL vs BC vs AIRL during training (online/<env>-<method>/curves.csv), per environment, and
their final numbers on the train, validation and test dynamics (summary.json)."""

import pandas as pd
import streamlit as st

from app import data, plots

X_AXES = {"generations / iterations": "step", "environment steps": "env_steps"}
METRICS = {"cross_entropy": "cross-entropy", "true_return": "true return"}
Y_TITLES = {"cross_entropy": "cross-entropy on held-out demos", "true_return": "true return"}
TABLE_METRICS = {"normalized_return": "normalized return", "return": "return", "cross_entropy": "cross-entropy"}
STEP_NAMES = "EvIL: generations, BC: epochs, AIRL: iterations"
BOUND = "true reward at the same k (bound)"
NULL = "null reward R = 0 at the same k"

st.title("Training curves")
st.caption(
    "EvIL, BC and AIRL while they train on the train dynamics: mean over seeds, shaded ± standard error. "
    "Final numbers on the train, the validation (where every choice is made) and the test (reported only) "
    "dynamics below."
)
x_label = st.radio("x-axis", list(X_AXES), horizontal=True, key="curves-x")
x = X_AXES[x_label]
x_title = f"step ({STEP_NAMES})" if x == "step" else "environment steps"


def method_lines(curves: dict[str, pd.DataFrame], metric: str) -> tuple[dict[str, pd.DataFrame], list[str]]:
    """Per method its mean ± se line, and the methods that have no value of ``metric`` against this x-axis."""
    lines, absent = {}, []
    for method, frame in curves.items():
        # BC never touches the environment: its env_steps are empty or all 0, which is no x-axis either.
        no_steps = x == "env_steps" and not frame["env_steps"].fillna(0).any()
        stats = data.curve_stats(frame, metric, x)
        if stats.empty or no_steps:
            absent.append(data.METHOD_TITLES[method])
        else:
            lines[data.METHOD_TITLES[method]] = stats
    return lines, absent


def curves_section(env: str) -> None:
    curves = {}
    for method in data.ONLINE_METHODS:
        with data.show_problems():
            curves[method] = data.load_training_curves(env, method)
    if not curves:
        return
    colours = {data.METHOD_TITLES[m]: c for m, c in plots.METHOD_COLOURS.items()}
    notes = []
    for column, (metric, title) in zip(st.columns(2), METRICS.items(), strict=True):
        lines, absent = method_lines(curves, metric)
        if absent:
            notes.append(f"{', '.join(absent)}: no {title} against {x_label} (not measured during training).")
        with column:
            fig = plots.band_figure(lines, colours, f"{data.ENV_TITLES[env]}: {title}", x_title, Y_TITLES[metric])
            st.plotly_chart(fig, width="stretch", key=f"curves-{env}-{metric}")
    seeds = sorted({int(s) for frame in curves.values() for s in frame["seed"].unique()})
    st.caption(f"Seeds {', '.join(map(str, seeds))}. " + " ".join(notes))
    if "evil" in curves:
        diagnostics_section(env, curves["evil"])


def diagnostics_section(env: str, frame: pd.DataFrame) -> None:
    charts = []
    if "true_fitness" in frame.columns:
        lines = {"EvIL (learned reward)": data.curve_stats(frame, "cross_entropy", x)}
        lines[BOUND] = data.curve_stats(frame, "true_fitness", x)
        dashed = (BOUND,)
        if "null_fitness" in frame.columns:
            lines[NULL] = data.curve_stats(frame, "null_fitness", x)
            dashed = (BOUND, NULL)
        colours = {"EvIL (learned reward)": plots.METHOD_COLOURS["evil"], NULL: plots.NULL_COLOUR}
        title = f"{data.ENV_TITLES[env]}: EvIL fitness and its bound"
        charts.append((plots.band_figure(lines, colours, title, x_title, "cross-entropy", dashed=dashed), "ce"))
    if "k" in frame.columns:
        lines = {"k": data.curve_stats(frame, "k", x)}
        colours = {"k": plots.METHOD_COLOURS["evil"]}
        title = f"{data.ENV_TITLES[env]}: EvIL inner-loop length"
        charts.append((plots.band_figure(lines, colours, title, x_title, "inner-loop steps k"), "k"))
    if not charts:
        return
    st.subheader("EvIL diagnostics")
    for column, (fig, name) in zip(st.columns(2), charts, strict=False):
        with column:
            st.plotly_chart(fig, width="stretch", key=f"diag-{env}-{name}")
    st.caption(
        "EvIL's fitness is the cross-entropy on the demonstrations of a policy trained for k inner-loop steps on "
        "the learned reward (lower is better); the dashed bound is the same with the true reward in its place, and "
        "the null line with R = 0. Where the bound is not clearly below the null line, the fitness cannot lead the "
        "search to the true reward at this k."
    )


def final_section(env: str, rows: pd.DataFrame) -> None:
    table = data.final_numbers(rows, env)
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
        shown[title] = [data.format_mean_se(m, s) for m, s in zip(means, ses, strict=True)]
    st.dataframe(shown, hide_index=True, width="stretch")
    st.caption(
        "Mean ± standard error over seeds. Train dynamics: the online stage's rows; validation dynamics (where "
        "every hyperparameter choice is made) and test dynamics (reported only): the transfer stage's; expert and "
        "random: the experts stage's references. Normalized return: 0 = random policy, 1 = expert."
    )


online = data.online_dir()

for tab, env in zip(st.tabs([data.ENV_TITLES[e] for e in data.ONLINE_ENVS]), data.ONLINE_ENVS, strict=True):
    with tab:
        if online.is_dir():
            curves_section(env)
        else:
            st.info(f"`{online}` is missing. Train EvIL, BC and AIRL with `{data.REPRO_ONLINE}`.")
        st.subheader("Final numbers")
        with data.show_problems():
            final_section(env, data.load_summary()[0])
