"""The per-seed drilldown of the Training curves page: each seed's curve (seeds switched on and off) and each
seed's final numbers, so a mean ± se can be traced back to the runs behind it."""

from __future__ import annotations

import pandas as pd
import plotly.graph_objects as go
import streamlit as st

from app import data, series
from app.tables import MAIN_STAGE_FOR

SEED_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def seed_figure(frame: pd.DataFrame, metric: str, seeds: list[int], title: str, x_title: str, y_title: str):
    """One line per chosen seed, named ``seed <s>``; NaN points left out (the line bridges them)."""
    fig = go.Figure()
    for i, seed in enumerate(seeds):
        run = frame[(frame["seed"] == seed) & frame[metric].notna()]
        fig.add_trace(
            go.Scatter(
                x=run["step"],
                y=run[metric],
                mode="lines",
                name=f"seed {seed}",
                line={"color": SEED_COLOURS[i % len(SEED_COLOURS)], "width": 1.5},
                hovertemplate=f"seed {seed}<br>{x_title} %{{x}}<br>%{{y:.4g}}<extra></extra>",
            )
        )
    fig.update_xaxes(title=x_title, showgrid=True, gridcolor="#eee")
    fig.update_yaxes(title=y_title, showgrid=True, gridcolor="#eee")
    fig.update_layout(
        title={"text": title, "x": 0.02},
        height=340,
        margin={"l": 40, "r": 20, "t": 50, "b": 60},
        plot_bgcolor="white",
        legend={"orientation": "h", "yref": "container", "y": 0.0, "yanchor": "bottom"},
    )
    return fig


def seed_rows(rows: pd.DataFrame, env: str, seeds: list[int]) -> pd.DataFrame:
    """The final numbers of ``env`` per seed: EvIL, BC and AIRL on train (online stage), val and test (transfer)."""
    main = rows[
        (rows["env"] == env)
        & rows["method"].isin(data.ONLINE_METHODS)
        & (rows["stage"] == rows["dynamics"].map(MAIN_STAGE_FOR))
        & rows["seed"].isin(seeds)
    ]
    order = data.order_key(main["method"], data.METHODS), data.order_key(main["dynamics"], data.DYNAMICS)
    keyed = main.assign(_m=order[0], _d=order[1]).sort_values(["_m", "_d", "seed"])
    return pd.DataFrame(
        {
            "method": keyed["method"].map(lambda m: data.METHOD_TITLES.get(m, m)),
            "dynamics": keyed["dynamics"].map(data.dynamics_title),
            "seed": keyed["seed"],
            "stage": keyed["stage"],
            "normalized return": keyed["normalized_return"],
            "cross-entropy (nats)": keyed["cross_entropy"],
            "return": keyed["return"],
        }
    ).reset_index(drop=True)


def seed_section(env: str, curves: dict[str, pd.DataFrame], rows: pd.DataFrame | None) -> None:
    """A toggle, then a seed picker, one chart per method (its own axis, one line per seed), the per-seed table."""
    present = sorted({int(s) for frame in curves.values() for s in frame["seed"].unique()})
    if rows is not None:
        present = sorted(set(present) | {int(s) for s in rows.loc[rows["env"] == env, "seed"].unique()})
    # Off by default: the per-seed figures are the page's largest (every point of every seed).
    if not st.toggle(f"Per-seed drilldown ({len(present)} seeds)", key=f"seeds-on-{env}"):
        return
    with st.container(border=True):
        chosen = st.multiselect("Seeds", present, default=present, key=f"seeds-{env}")
        figures = []
        for method, frame in curves.items():
            title, step = data.METHOD_TITLES[method], series.NATIVE_STEP[method]
            metric = "cross_entropy" if frame["cross_entropy"].notna().any() else "true_return"
            y_title = "cross-entropy (nats)" if metric == "cross_entropy" else "true return"
            fig_title = f"{data.ENV_TITLES[env]}: {title} per {step}, each seed"
            figures.append((method, seed_figure(frame, metric, chosen, fig_title, step, y_title)))
        for column, (method, fig) in zip(st.columns(max(len(figures), 1)), figures, strict=False):
            with column:
                st.plotly_chart(fig, width="stretch", key=f"seeds-{env}-{method}")
        st.caption(
            "The same columns as the charts above, one line per seed: "
            + "; ".join(f"{data.METHOD_TITLES[m]}: {series.CE_MEANING[m]}" for m in curves if m != "airl")
            + "."
        )
        if rows is not None:
            st.dataframe(seed_rows(rows, env, chosen), hide_index=True, width="stretch")
            st.caption(
                "Each seed's final numbers: train dynamics from the online stage, validation and test from the "
                "transfer stage (the rows the means above and on the Overview are taken over)."
            )
