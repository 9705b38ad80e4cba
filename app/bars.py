"""Bar charts of the comparison (``app.tables.comparison_cells``): one panel per environment, dynamics on the
x-axis, one bar per method column, error bars ± standard error. Pure: no Streamlit, no file I/O."""

from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from app.data import ENV_TITLES, METHOD_TITLES, dynamics_title
from app.plots import METHOD_COLOURS
from app.tables import column_order

# Columns that are neither EvIL, BC nor AIRL of the main stages (variants, ablations) take these in turn.
OTHER_COLOURS = ("#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")


def column_colours(columns: list[str]) -> dict[str, str]:
    main = {METHOD_TITLES[m]: c for m, c in METHOD_COLOURS.items()}
    others = [c for c in columns if c not in main]
    return {**main, **{c: OTHER_COLOURS[i % len(OTHER_COLOURS)] for i, c in enumerate(others)}}


def comparison_bars(cells: pd.DataFrame, metric: str, title: str, y_title: str) -> go.Figure:
    """One bar per (env, dynamics, column) with its mean ``metric`` and ± se error bar; every env its own panel
    and y-axis (cross-entropies of different environments are not on one scale). Hover names the seed count."""
    envs = list(dict.fromkeys(cells["env"]))
    fig = make_subplots(rows=1, cols=max(len(envs), 1), subplot_titles=[ENV_TITLES.get(e, e) for e in envs])
    columns = column_order(cells) if len(cells) else []
    colours = column_colours(columns)
    for index, env in enumerate(envs, start=1):
        in_env = cells[cells["env"] == env]
        for column in columns:
            bars = in_env[(in_env["column"] == column) & in_env[f"{metric}_mean"].notna()]
            if bars.empty:
                continue
            fig.add_trace(
                go.Bar(
                    x=[dynamics_title(d) for d in bars["dynamics"]],
                    y=bars[f"{metric}_mean"].to_numpy(dtype=float),
                    error_y={"type": "data", "array": np.nan_to_num(bars[f"{metric}_se"].to_numpy(dtype=float))},
                    name=column,
                    legendgroup=column,
                    showlegend=index == 1 or column not in set(cells[cells["env"].isin(envs[: index - 1])]["column"]),
                    marker_color=colours[column],
                    customdata=np.stack([bars[f"{metric}_se"].to_numpy(dtype=float), bars["seeds"]], axis=-1),
                    hovertemplate=(
                        f"{column}<br>%{{x}}<br>%{{y:.4g}} ± %{{customdata[0]:.2g}}"
                        " (n=%{customdata[1]})<extra></extra>"
                    ),
                ),
                row=1,
                col=index,
            )
    fig.update_yaxes(showgrid=True, gridcolor="#eee")
    fig.update_yaxes(title=y_title, row=1, col=1)
    fig.update_layout(
        title={"text": title, "x": 0.02},
        barmode="group",
        height=360,
        margin={"l": 40, "r": 20, "t": 60, "b": 60},
        plot_bgcolor="white",
        legend={"orientation": "h", "yref": "container", "y": 0.0, "yanchor": "bottom"},
    )
    return fig
