"""Offline variants (issue 15): EvIL from one Pointmass trajectory with no access to the environment, 2a-2f and BC
side by side (true-env return, cross-entropy, the model's held-out error; mean ± se over seeds), their curves over
generations, and what each learned model believes beside what the true environment did from the same starts."""

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import streamlit as st

from app import data
from app import offline_files as of
from app.curve_files import curve_stats
from app.plots import band_figure

st.title("Offline variants")
st.caption(
    "EvIL with no access to the environment: every variant sees one expert trajectory of the point mass and learns "
    "its reward inside a learned model (2a-2e); 2f is EvIL in the true environment, BC clones the same trajectory. "
    "Every policy is run in the TRUE point mass: normalised return (expert 1, random 0) and cross-entropy on held-out "
    "expert rollouts, mean ± standard error over seeds."
)

present = of.present()
if not present:
    st.info(
        f"Offline variants: not run yet (no `offline/` results in `{data.results_dir()}`). Make them with "
        f"`dvc repro offline`.",
        icon=":material/hourglass_empty:",
    )
    st.stop()


def _variant_of(row) -> str:
    return "bc" if row["method"] == "bc" else row["variant"]


def _mean_se(values: pd.Series) -> str:
    x = values.dropna().to_numpy(dtype=float)
    if not len(x):
        return "n/a"
    se = x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else float("nan")
    return f"{x.mean():.3f} ± {'n/a' if np.isnan(se) else f'{se:.3f}'}"


with data.show_problems():
    rows, _ = data.load_summary()
    rows = rows[rows["stage"] == "offline"].copy()
    if rows.empty:
        st.info(
            "summary.json has no offline rows yet: run `dvc repro offline report`.", icon=":material/hourglass_empty:"
        )
    else:
        rows["what"] = [_variant_of(r) for _, r in rows.iterrows()]
        mse = rows["model_heldout_mse"] if "model_heldout_mse" in rows else pd.Series(np.nan, index=rows.index)
        rows["model_heldout_mse"] = pd.to_numeric(mse, errors="coerce")
        table = []
        for variant in [v for v in of.VARIANTS if v in set(rows["what"])]:
            group = rows[rows["what"] == variant]
            table.append(
                {
                    "variant": of.TITLES[variant],
                    "seeds": int(group["seed"].nunique()),
                    "normalised return": _mean_se(group["normalized_return"]),
                    "cross-entropy": _mean_se(group["cross_entropy"]),
                    "model held-out MSE": _mean_se(group["model_heldout_mse"]),
                    "true-env steps": int(group["env_steps"].max()),
                }
            )
        st.dataframe(pd.DataFrame(table), hide_index=True, key="off-table")
        means = (
            rows.groupby("what")["normalized_return"]
            .agg(["mean", "sem"])
            .reindex([v for v in of.VARIANTS if v in set(rows["what"])])
        )
        fig = go.Figure(
            go.Bar(
                x=list(means.index),
                y=means["mean"],
                error_y={"type": "data", "array": means["sem"].fillna(0.0)},
                marker_color=["#888" if v == "bc" else "#1f77b4" for v in means.index],
                name="normalised return",
            )
        )
        if "bc" in means.index:
            fig.add_hline(y=float(means.loc["bc", "mean"]), line_dash="dot", annotation_text="BC")
        fig.update_layout(title={"text": "Normalised return in the true point mass (± se)", "x": 0.02}, height=360)
        st.plotly_chart(fig, width="stretch", key="off-bars")
        st.caption("Grey: BC, the baseline every variant should beat; the dotted line is its mean.")

st.subheader("Curves over generations")
curve_variants = [v for v in present if v != "bc"]
if curve_variants:
    with data.show_problems():
        metric = st.radio(
            "Curve",
            ["fitness_mean", "model_demo_mse"],
            horizontal=True,
            format_func={"fitness_mean": "members' fitness", "model_demo_mse": "evolved model's error"}.get,
            key="off-metric",
        )
        lines = {}
        for variant in curve_variants:
            frame = of.load_curves(variant)
            if metric in frame and frame[metric].notna().any():
                lines[variant] = curve_stats(frame, metric)
        if lines:
            colours = dict(zip(lines, ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"], strict=False))
            title = {"fitness_mean": "Members' mean fitness (cross-entropy on the trajectory)",
                     "model_demo_mse": "The evolved model's one-step error on the trajectory"}[metric]  # fmt: skip
            st.plotly_chart(band_figure(lines, colours, title, "generation", metric), width="stretch", key="off-curves")
        else:
            st.info("No variant has that curve (only the evolved models, 2a-2c, have a model error).")

st.subheader("What each model believes")
model_variants = [v for v in present if v not in ("2f", "bc")]
if model_variants:
    with data.show_problems():
        left, right = st.columns([1, 3])
        variant = left.selectbox("Variant", model_variants, format_func=of.TITLES.get, key="off-model")
        rollouts = of.load_rollouts(variant)
        seeds = [int(s) for s in rollouts["seeds"]]
        if not seeds:
            st.info(f"{of.TITLES[variant]} saved no believed paths.")
        else:
            seed = left.selectbox("Seed", seeds, key="off-seed")
            believed = rollouts["believed"][seeds.index(seed)]
            fig = go.Figure()
            for i, (real, mine) in enumerate(zip(rollouts["real"], believed, strict=True)):
                show = i == 0
                fig.add_trace(go.Scatter(x=real[:, 0], y=real[:, 1], mode="lines+markers", name="true environment",
                                         line={"color": "black"}, legendgroup="real", showlegend=show))  # fmt: skip
                fig.add_trace(go.Scatter(x=mine[:, 0], y=mine[:, 1], mode="lines+markers", name="the model believes",
                                         line={"color": "#d62728", "dash": "dash"}, legendgroup="model",
                                         showlegend=show))  # fmt: skip
            fig.update_xaxes(range=[-1.05, 1.05], title="x")
            fig.update_yaxes(range=[-1.05, 1.05], title="y", scaleanchor="x")
            fig.update_layout(title={"text": f"{of.TITLES[variant]}, seed {seed}: held-out expert actions replayed",
                                     "x": 0.02}, height=520)  # fmt: skip
            right.plotly_chart(fig, width="stretch", key="off-beliefs")
            st.caption(
                "Black: held-out expert trajectories in the true point mass. Red: the same actions replayed open loop "
                "in the seed's final model from the same start. A jump in black is the goal re-drawing the agent."
            )
