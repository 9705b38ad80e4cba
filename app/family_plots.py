"""The Transfer-over-families page's tables and figures: pure functions of the family rows (``app.data.load_family``)
and of arrays, no Streamlit, no I/O."""

from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.graph_objects as go

from app.data import METHOD_TITLES, sorted_names
from app.plots import BOUND_COLOUR, METHOD_COLOURS, _layout, _rgba, gridworld_figure

METHODS = ("evil", "bc", "airl", "true_reward")  # the learners, then the ceiling
LEARNERS = METHODS[:3]
TITLES = {**METHOD_TITLES, "true_reward": "true-reward judge"}
COLOURS = {**METHOD_COLOURS, "true_reward": BOUND_COLOUR}
REFERENCE_TITLES = {"oracle": "oracle", "true_reward": "true-reward judge"}
LOG_PARAMS = ("torque_scale",)  # a multiplicative axis: its members are spread evenly in log space
WORST = 4


def title(method: str) -> str:
    return TITLES.get(method, method)


def methods(rows: pd.DataFrame) -> list[str]:
    """The methods of ``rows`` in display order (the learners, the judge, then any other)."""
    return sorted_names(rows["method"], METHODS)


def member_means(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per (method, member) of one env and family: ``value``, the ``mean``, ``low`` (min) and ``high`` (max)
    normalised return over seeds and how many ``seeds``; sorted by method, then value."""
    grouped = rows.groupby(["method", "member"])
    means = grouped.agg(
        value=("value", "first"),
        mean=("normalized_return", "mean"),
        low=("normalized_return", "min"),
        high=("normalized_return", "max"),
        seeds=("seed", "nunique"),
    ).reset_index()
    rank = {m: i for i, m in enumerate(methods(rows))}
    means["rank"] = means["method"].map(rank)
    return means.sort_values(["rank", "value", "member"], ignore_index=True).drop(columns="rank")


def spread_table(means: pd.DataFrame) -> pd.DataFrame:
    """Median and interquartile range over members (each the mean over seeds), per method: what the box draws."""
    records = []
    for method, rows in means.groupby("method", sort=False):
        q1, median, q3 = np.nanpercentile(rows["mean"], [25, 50, 75])
        records.append({"method": title(method), "members": len(rows), "median": median, "Q1": q1, "Q3": q3,
                        "IQR": q3 - q1})  # fmt: skip
    return pd.DataFrame.from_records(records)


def worst_members(means: pd.DataFrame, method: str, count: int = WORST) -> pd.DataFrame:
    """The ``count`` members with the lowest mean normalised return of ``method`` (ties: the lower member id)."""
    rows = means[means["method"] == method]
    return rows.sort_values(["mean", "member"], ignore_index=True).head(count)


def _references(fig: go.Figure, reference: str) -> None:
    fig.add_hline(y=0, line={"color": "#999", "dash": "dot"}, annotation_text="random")
    fig.add_hline(y=1, line={"color": "black", "dash": "dot"}, annotation_text=reference)


def box_figure(means: pd.DataFrame, param: str, reference: str, heading: str) -> go.Figure:
    """A box per method over members, every member drawn as a point (hover: member and its ``param`` value)."""
    fig = go.Figure()
    for method, rows in means.groupby("method", sort=False):
        fig.add_trace(
            go.Box(
                y=rows["mean"].to_numpy(dtype=float),
                name=title(method),
                boxpoints="all",
                jitter=0.4,
                pointpos=0,
                marker={"color": COLOURS.get(method, BOUND_COLOUR), "size": 7},
                line={"color": COLOURS.get(method, BOUND_COLOUR)},
                customdata=np.stack([rows["member"], rows["value"], rows["seeds"]], axis=-1),
                hovertemplate=(
                    f"{title(method)}<br>member %{{customdata[0]}}, {param} = %{{customdata[1]:.4g}}<br>"
                    "normalised return %{y:.3f} (mean over %{customdata[2]} seeds)<extra></extra>"
                ),
            )
        )
    _references(fig, reference)
    fig.update_yaxes(title="normalised return", showgrid=True, gridcolor="#eee")
    fig.update_layout(showlegend=False)
    return _layout(fig, heading, 420)


def curve_figure(means: pd.DataFrame, param: str, reference: str, heading: str) -> go.Figure:
    """Normalised return against ``param``: the mean over seeds per member, a line per method in order of value,
    with a min..max band over seeds (none where a method has one seed)."""
    fig = go.Figure()
    for method, rows in means.groupby("method", sort=False):
        rows = rows.sort_values(["value", "member"])
        name, colour = title(method), COLOURS.get(method, BOUND_COLOUR)
        x = rows["value"].to_numpy(dtype=float)
        if rows["seeds"].max() > 1:
            fig.add_trace(
                go.Scatter(
                    x=np.concatenate([x, x[::-1]]),
                    y=np.concatenate([rows["high"], rows["low"][::-1]]),
                    mode="lines", name=f"{name} min..max", fill="toself", fillcolor=_rgba(colour, 0.18),
                    line={"width": 0}, legendgroup=name, showlegend=False, hoverinfo="skip",
                )
            )  # fmt: skip
        fig.add_trace(
            go.Scatter(
                x=x, y=rows["mean"].to_numpy(dtype=float), mode="lines+markers", name=name,
                line={"color": colour, "width": 2}, marker={"size": 6}, legendgroup=name,
                customdata=np.stack([rows["member"], rows["low"], rows["high"], rows["seeds"]], axis=-1),
                hovertemplate=(
                    f"{name}<br>member %{{customdata[0]}}, {param} = %{{x:.4g}}<br>mean %{{y:.3f}}, "
                    "min %{customdata[1]:.3f}, max %{customdata[2]:.3f} over %{customdata[3]} seeds<extra></extra>"
                ),
            )
        )  # fmt: skip
    _references(fig, reference)
    fig.update_xaxes(title=param, showgrid=True, gridcolor="#eee", type="log" if param in LOG_PARAMS else "linear")
    fig.update_yaxes(title="normalised return", showgrid=True, gridcolor="#eee")
    return _layout(fig, heading, 420)


def layout_figure(walls: np.ndarray, agent: np.ndarray, goals: np.ndarray, heading: str) -> go.Figure:
    """One member's wall layout with goal 1, goal 2 (numbered stars) and the agent's path."""
    fig = gridworld_figure(walls, agent, goals, heading)
    shown = goals[(goals >= 0).all(axis=1)]
    fig.update_traces(
        selector={"name": "goal"}, mode="markers+text", text=[str(i + 1) for i in range(len(shown))],
        textposition="top right", textfont={"size": 14, "color": "black"},
    )  # fmt: skip
    fig.update_layout(height=340, margin={"l": 30, "r": 10, "t": 50, "b": 60})
    return fig
