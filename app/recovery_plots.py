"""Plotly figures of the Environment recovery page: pure functions of arrays/DataFrames, no Streamlit, no I/O."""

from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.graph_objects as go

from app.plots import GOAL_COLOUR, OBSTACLE_COLOUR, REWARD_COLOURSCALE, _layout, _star
from app.recovery_files import obstacle_centre

TRUE_COLOUR = "rgb(200, 60, 60)"
INIT_COLOUR = "rgb(120, 120, 120)"
RECOVERED_COLOUR = "rgb(31, 119, 180)"
ANGLES = np.linspace(0.0, 2.0 * np.pi, 73)


def _circle(r: float, theta: float, radius: float, name: str, colour: str, dash: str, fill: str | None) -> go.Scatter:
    """An obstacle as a closed polygon (a trace, not a layout shape: it joins the legend and the autorange)."""
    cx, cy = obstacle_centre(r, theta)
    extra = {"fill": "toself", "fillcolor": fill} if fill else {}
    return go.Scatter(
        x=cx + radius * np.cos(ANGLES),
        y=cy + radius * np.sin(ANGLES),
        mode="lines",
        name=name,
        line={"color": colour, "dash": dash, "width": 2},
        hovertemplate=f"{name}: centre ({cx:.3f}, {cy:.3f}), radius {radius:.3f}<extra></extra>",
        **extra,
    )


def _goal(x: float, y: float, name: str, marker: dict) -> go.Scatter:
    return go.Scatter(
        x=[x], y=[y], mode="markers", name=name, marker=marker,
        hovertemplate=f"{name}: ({x:.3f}, {y:.3f})<extra></extra>",
    )  # fmt: skip


def _demos(xy: np.ndarray) -> go.Scatter:
    """Every demonstration as one grey trace (NaN rows break the line between episodes)."""
    gaps = np.full((len(xy), 1, 2), np.nan)
    flat = np.concatenate([xy, gaps], axis=1).reshape(-1, 2)
    return go.Scatter(
        x=flat[:, 0], y=flat[:, 1], mode="lines", name="expert demos",
        line={"color": "rgba(90, 90, 90, 0.45)", "width": 1}, hoverinfo="skip",
    )  # fmt: skip


def _arena_axes(fig: go.Figure) -> None:
    fig.update_xaxes(
        range=[-1.05, 1.05], title="x", showgrid=True, gridcolor="#eee", zeroline=False, constrain="domain"
    )
    fig.update_yaxes(
        range=[-1.05, 1.05], title="y", showgrid=True, gridcolor="#eee", zeroline=False,
        scaleanchor="x", scaleratio=1, constrain="domain",
    )  # fmt: skip


def _overlays(fig: go.Figure, goal_true, obstacle_true, init, recovered, recovered_label: str) -> None:
    """True (red, filled), initial (grey dotted) and recovered (blue dashed) obstacle and goal.

    goal_true: (x, y); obstacle_true: (r, theta, radius), radius <= 0: none; init, recovered: the five
    parameters (goal_x, goal_y, obstacle_r, obstacle_theta, obstacle_radius).
    """
    if obstacle_true[2] > 0:
        fig.add_trace(_circle(*obstacle_true, "true obstacle", TRUE_COLOUR, "solid", OBSTACLE_COLOUR))
    fig.add_trace(_circle(*init[2:], "initial obstacle", INIT_COLOUR, "dot", None))
    fig.add_trace(_circle(*recovered[2:], f"recovered obstacle ({recovered_label})", RECOVERED_COLOUR, "dash", None))
    fig.add_trace(_goal(*goal_true, "true goal", _star(20)))
    fig.add_trace(_goal(*init[:2], "initial goal", {"symbol": "star-open", "size": 16, "color": INIT_COLOUR}))
    recovered_marker = {"symbol": "x", "size": 13, "color": RECOVERED_COLOUR, "line": {"width": 1, "color": "white"}}
    fig.add_trace(_goal(*recovered[:2], f"recovered goal ({recovered_label})", recovered_marker))


def arena_figure(arena: dict, seed_index: int, generation: int, title: str) -> go.Figure:
    """The arena with the expert's demos and the truth, the initial value and seed ``seed_index``'s ES mean after
    ``generation`` (0: the initial value; g >= 1: ``history[seed, g - 1]``)."""
    init = arena["inits"]
    recovered = init if generation == 0 else arena["history"][seed_index, generation - 1]
    fig = go.Figure([_demos(arena["demo_xy"])])
    _overlays(fig, arena["goal_true"], arena["obstacle_true"], init, recovered, f"generation {generation}")
    _arena_axes(fig)
    return _layout(fig, title, 520)


def field_figure(x, y, field: np.ndarray, zrange: tuple[float, float], arena: dict, recovered, title: str):
    """A reward field over the arena on the colour scale ``zrange`` (shared by the true and recovered fields)."""
    heat = go.Heatmap(
        z=field, x=x, y=y, zmin=zrange[0], zmax=zrange[1], colorscale=REWARD_COLOURSCALE,
        colorbar={"title": {"text": "reward", "side": "right"}, "thickness": 10, "len": 0.8},
        hovertemplate="x %{x:.2f}, y %{y:.2f}: %{z:.4g}<extra></extra>", name="reward",
    )  # fmt: skip
    fig = go.Figure([heat])
    if recovered is None:  # the true field: only the truth drawn on it
        if arena["obstacle_true"][2] > 0:
            fig.add_trace(_circle(*arena["obstacle_true"], "true obstacle", TRUE_COLOUR, "solid", None))
        fig.add_trace(_goal(*arena["goal_true"], "true goal", _star(18)))
    else:
        fig.add_trace(_circle(*recovered[2:], "recovered obstacle", "white", "dash", None))
        fig.add_trace(_goal(*recovered[:2], "recovered goal", {"symbol": "x", "size": 12, "color": "white"}))
    _arena_axes(fig)
    fig.update_layout(showlegend=False)
    return _layout(fig, title, 440)


def visits_figure(arena: dict, recovered, bins: int, title: str) -> go.Figure:
    """Where the expert goes: a histogram of the demos' positions, with the recovered obstacle drawn on it."""
    points = arena["demo_xy"].reshape(-1, 2)
    points = points[np.isfinite(points).all(axis=1)]
    edges = np.linspace(-1.0, 1.0, bins + 1)
    counts, _, _ = np.histogram2d(points[:, 0], points[:, 1], bins=[edges, edges])
    centres = (edges[:-1] + edges[1:]) / 2
    heat = go.Heatmap(
        z=np.where(counts.T > 0, counts.T, np.nan), x=centres, y=centres, colorscale="Greys",
        colorbar={"title": {"text": "visits", "side": "right"}, "thickness": 10, "len": 0.8},
        hovertemplate="x %{x:.2f}, y %{y:.2f}: %{z:.0f} positions<extra></extra>", name="visits",
    )  # fmt: skip
    fig = go.Figure([heat])
    fig.add_trace(_circle(*recovered[2:], "recovered obstacle", RECOVERED_COLOUR, "dash", None))
    fig.add_trace(_goal(*arena["goal_true"], "goal", {**_star(18), "color": GOAL_COLOUR}))
    _arena_axes(fig)
    fig.update_layout(showlegend=False)
    return _layout(fig, title, 440)


def estimate_figure(frame: pd.DataFrame, param: str, truth: float | None, init: float | None, title: str):
    """A parameter's ES-mean value per generation, one line per seed; the truth and the initial value as
    horizontal lines (the truth only where there is one)."""
    fig = go.Figure()
    for seed, rows in frame.groupby("seed", sort=True):
        fig.add_trace(go.Scatter(x=rows["generation"], y=rows[param], mode="lines", name=f"seed {seed}"))
    if truth is not None:
        # Black, not the arena's red: the seeds' lines take the palette's colours, red among them.
        fig.add_hline(y=truth, line={"color": "black", "width": 2}, annotation_text=f"truth {truth:.4g}")
    if init is not None:
        fig.add_hline(
            y=init, line={"color": INIT_COLOUR, "dash": "dot"}, annotation_text=f"initial {init:.4g}",
            annotation_position="bottom right",
        )  # fmt: skip
    fig.update_xaxes(title="generation", showgrid=True, gridcolor="#eee")
    fig.update_yaxes(title=param, showgrid=True, gridcolor="#eee")
    return _layout(fig, title, 420)
