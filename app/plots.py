"""Plotly figures for the dashboard pages: pure functions of arrays/DataFrames, no Streamlit, no file I/O."""

from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.graph_objects as go

PATH_COLOURSCALE = "Viridis"
GOAL_COLOUR = "#f2b701"
WALL_COLOUR = "#3b3b3b"
FLOOR_COLOUR = "#eef0f3"
OBSTACLE_COLOUR = "rgba(200, 60, 60, 0.35)"
# train blue, validation (where choices are made) purple, test (reported only) red
DYNAMICS_COLOURS = {"train": "#1f77b4", "val": "#9467bd", "test": "#d62728"}


def _layout(fig: go.Figure, title: str, height: int) -> go.Figure:
    fig.update_layout(
        title={"text": title, "x": 0.02},
        height=height,
        margin={"l": 40, "r": 20, "t": 50, "b": 80},
        plot_bgcolor="white",
        # Anchored to the figure's bottom edge, not the plot area, so it never covers the x-axis title.
        legend={"orientation": "h", "yref": "container", "y": 0.0, "yanchor": "bottom"},
    )
    return fig


def _star(size: int, found: bool = False) -> dict:
    """A goal's star marker: gold, or hollow white once found."""
    return {
        "symbol": "star-open" if found else "star",
        "size": size,
        "color": "white" if found else GOAL_COLOUR,
        "line": {"width": 2 if found else 1, "color": "white" if found else "black"},
    }


def _points(x, y, name: str, marker: dict) -> go.Scatter:
    return go.Scatter(x=x, y=y, mode="markers", name=name, marker=marker)


def _path(x, y, name: str, line: dict, size: int, **extra) -> go.Scatter:
    """An episode's path, its markers coloured from the first step (dark) to the last."""
    marker = {"size": size, "color": np.arange(len(x)), "colorscale": PATH_COLOURSCALE}
    return go.Scatter(x=x, y=y, mode="lines+markers", name=name, line=line, marker=marker, **extra)


def _start(x, y, size: int) -> go.Scatter:
    """The episode's first position, as a thick black ring."""
    return _points(x, y, "start", {"symbol": "circle-open", "size": size, "color": "black", "line": {"width": 3}})


def _grid_axes(fig: go.Figure, height: int, width: int, titles: tuple[str, str] | None = None) -> None:
    """Square cells at integer (col, row), row 0 on top; `titles`: the x and y axis titles, if any.
    constrain="domain": the equal-aspect constraint shrinks the drawing area instead of padding the range."""
    grid = {"dtick": 1, "showgrid": False, "zeroline": False}
    x_title, y_title = ({"title": t} for t in titles) if titles else ({}, {})
    fig.update_xaxes(range=[-0.5, width - 0.5], **grid, **x_title, constrain="domain")
    fig.update_yaxes(range=[height - 0.5, -0.5], **grid, **y_title, scaleanchor="x", scaleratio=1, constrain="domain")


def episode_length(valid: np.ndarray) -> int:
    """Steps before the first invalid one (the arrays pad finished episodes with -1 or NaN)."""
    invalid = np.flatnonzero(~valid)
    return int(invalid[0]) if invalid.size else int(valid.size)


def gridworld_figure(walls: np.ndarray, agent: np.ndarray, goals: np.ndarray, title: str) -> go.Figure:
    """One episode on the grid: walls dark, goals as stars, the path coloured from start (dark) to end.

    walls: bool[H, W]; agent: int[T, 2] (row, col), -1 after the end; goals: int[G, 2].
    """
    height, width = walls.shape
    steps = episode_length((agent >= 0).all(axis=1))
    path = agent[:steps]
    goals = goals[(goals >= 0).all(axis=1)]
    fig = go.Figure()
    # The gaps between heatmap cells draw the grid lines.
    fig.add_trace(
        go.Heatmap(
            z=walls.astype(int),
            x=np.arange(width),
            y=np.arange(height),
            zmin=0,
            zmax=1,
            colorscale=[[0.0, FLOOR_COLOUR], [1.0, WALL_COLOUR]],
            showscale=False,
            xgap=2,
            ygap=2,
            hovertemplate="row %{y}, col %{x}<extra></extra>",
        )
    )
    fig.add_trace(_points(goals[:, 1], goals[:, 0], "goal", _star(26)))
    if steps:
        line = {"color": "rgba(40, 40, 120, 0.5)", "width": 3}
        hover = "step %{customdata}: row %{y}, col %{x}<extra></extra>"
        steps_taken = {"customdata": np.arange(steps), "hovertemplate": hover}
        fig.add_trace(_path(path[:, 1], path[:, 0], "agent", line, 11, **steps_taken))
        fig.add_trace(_start(path[:1, 1], path[:1, 0], 24))
    _grid_axes(fig, height, width, ("col", "row"))
    return _layout(fig, title, 460)


def pointmass_figure(xy: np.ndarray, goals: np.ndarray, obstacle: np.ndarray, index: int, title: str) -> go.Figure:
    """Every demonstration in grey, episode ``index`` in colour with its goal; the obstacle as a circle.

    xy: float[N, T, 2] (NaN after the end); goals: float[N, 2]; obstacle: (cx, cy, r), r <= 0 for none.
    """
    fig = go.Figure()
    # One trace for all the other episodes (NaN breaks the line between them) keeps the figure light.
    others = np.concatenate([xy[np.arange(len(xy)) != index], np.full((len(xy) - 1, 1, 2), np.nan)], axis=1)
    flat = others.reshape(-1, 2)
    fig.add_trace(
        go.Scatter(
            x=flat[:, 0],
            y=flat[:, 1],
            mode="lines",
            name="other demos",
            line={"color": "rgba(120, 120, 120, 0.35)", "width": 1},
            hoverinfo="skip",
        )
    )
    path = xy[index][: episode_length(np.isfinite(xy[index]).all(axis=1))]
    fig.add_trace(_path(path[:, 0], path[:, 1], f"demo {index}", {"color": "rgba(40, 40, 120, 0.6)", "width": 2}, 6))
    fig.add_trace(_start(path[:1, 0], path[:1, 1], 16))
    fig.add_trace(_points(goals[index : index + 1, 0], goals[index : index + 1, 1], "goal", _star(22)))
    cx, cy, radius = (float(v) for v in obstacle)
    if radius > 0:
        # A filled polygon rather than a layout shape: it joins the legend and the axis autorange.
        angle = np.linspace(0.0, 2.0 * np.pi, 73)
        fig.add_trace(
            go.Scatter(
                x=cx + radius * np.cos(angle),
                y=cy + radius * np.sin(angle),
                mode="lines",
                name="obstacle",
                fill="toself",
                fillcolor=OBSTACLE_COLOUR,
                line={"color": "rgb(200, 60, 60)"},
                hoverinfo="skip",
            )
        )
    fig.update_xaxes(showgrid=True, gridcolor="#eee", zeroline=False, title="x")
    fig.update_yaxes(showgrid=True, gridcolor="#eee", zeroline=False, title="y", scaleanchor="x", scaleratio=1)
    return _layout(fig, title, 460)


def curves_figure(curves: dict[str, pd.DataFrame], title: str, titles: dict[str, str] | None = None) -> go.Figure:
    """True return against environment steps, one line per dynamics (the keys of ``curves``), named
    ``"<titles[dynamics]> dynamics"`` (default: the key) and coloured by ``DYNAMICS_COLOURS``. Updates in which
    no episode finished (NaN return) are dropped, so the line bridges them instead of breaking into dots."""
    fig = go.Figure()
    for dynamics, frame in curves.items():
        frame = frame[frame["true_return"].notna()]
        fig.add_trace(
            go.Scatter(
                x=frame["env_steps"],
                y=frame["true_return"],
                mode="lines+markers",
                name=f"{(titles or {}).get(dynamics, dynamics)} dynamics",
                line={"color": DYNAMICS_COLOURS.get(dynamics), "width": 2},
                marker={"size": 4},
                customdata=frame["update"],
                hovertemplate="update %{customdata}<br>%{x:,} env steps<br>return %{y:.3g}<extra></extra>",
            )
        )
    fig.update_xaxes(title="environment steps", showgrid=True, gridcolor="#eee")
    fig.update_yaxes(title="true return", showgrid=True, gridcolor="#eee")
    return _layout(fig, title, 380)


# ------------------------------------------------------------------------------------------- Online stage

METHOD_COLOURS = {"evil": "#1f77b4", "bc": "#ff7f0e", "airl": "#2ca02c"}
BOUND_COLOUR = "#7f7f7f"
NULL_COLOUR = "#d62728"  # the null reward's fitness beside the bound: the margin the ES has to work with
REWARD_COLOURSCALE = "Viridis"


def _rgba(colour: str, alpha: float) -> str:
    red, green, blue = (int(colour[i : i + 2], 16) for i in (1, 3, 5))
    return f"rgba({red}, {green}, {blue}, {alpha})"


def band_figure(
    lines: dict[str, pd.DataFrame],
    colours: dict[str, str],
    title: str,
    x_title: str,
    y_title: str,
    dashed: tuple[str, ...] = (),
) -> go.Figure:
    """Mean over seeds as a line with a shaded ± standard-error band, one per entry of ``lines``.

    lines: name -> the columns ``x, mean, se, seeds`` of ``app.curve_files.curve_stats`` (se NaN: no band there).
    The band is a closed polygon trace named ``"<name> ± se"``, drawn before its line and sharing its legend entry.
    """
    fig = go.Figure()
    for name, stats in lines.items():
        colour = colours.get(name, BOUND_COLOUR)
        x = stats["x"].to_numpy(dtype=float)
        mean = stats["mean"].to_numpy(dtype=float)
        se = np.nan_to_num(stats["se"].to_numpy(dtype=float))
        fig.add_trace(
            go.Scatter(
                x=np.concatenate([x, x[::-1]]),
                y=np.concatenate([mean + se, (mean - se)[::-1]]),
                mode="lines",
                name=f"{name} ± se",
                fill="toself",
                fillcolor=_rgba(colour, 0.2),
                line={"width": 0},
                legendgroup=name,
                showlegend=False,
                hoverinfo="skip",
            )
        )
        fig.add_trace(
            go.Scatter(
                x=x,
                y=mean,
                mode="lines",
                name=name,
                line={"color": colour, "width": 2, "dash": "dash" if name in dashed else "solid"},
                legendgroup=name,
                customdata=np.stack([stats["se"].to_numpy(dtype=float), stats["seeds"].to_numpy()], axis=-1),
                hovertemplate=(
                    f"{name}<br>%{{x:,}}<br>%{{y:.4g}} ± %{{customdata[0]:.2g}}"
                    " (%{customdata[1]} seeds)<extra></extra>"
                ),
            )
        )
    fig.update_xaxes(title=x_title, showgrid=True, gridcolor="#eee")
    fig.update_yaxes(title=y_title, showgrid=True, gridcolor="#eee")
    return _layout(fig, title, 380)


def min_max(values: np.ndarray) -> np.ndarray:
    """Rescale the finite values to [0, 1] (a constant map becomes 0.5); NaN stays NaN."""
    values = np.asarray(values, dtype=float)
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return values.copy()
    low, high = finite.min(), finite.max()
    if high - low <= 1e-12 * max(1.0, abs(high)):
        return np.where(np.isfinite(values), 0.5, np.nan)
    return (values - low) / (high - low)


def _reward_heatmap(x: np.ndarray, y: np.ndarray, raw: np.ndarray, hover: str, **extra) -> go.Heatmap:
    return go.Heatmap(
        z=min_max(raw),
        x=x,
        y=y,
        zmin=0.0,
        zmax=1.0,
        colorscale=REWARD_COLOURSCALE,
        colorbar={"title": {"text": "scaled", "side": "right"}, "thickness": 10, "len": 0.8},
        customdata=raw,
        hovertemplate=hover + "<br>scaled %{z:.2f}, raw %{customdata:.4g}<extra></extra>",
        name="reward",
        **extra,
    )


def _goal_marker(x, y, name: str, text: list[str], found: bool) -> go.Scatter:
    return go.Scatter(
        x=x,
        y=y,
        mode="markers+text",
        name=name,
        text=text,
        textposition="middle center",
        textfont={"color": "black", "size": 11},
        marker=_star(30, found),
        hoverinfo="skip",
    )


def reward_grid_figure(
    reward: np.ndarray, walls: np.ndarray | None, goals: np.ndarray, found: int, title: str
) -> go.Figure:
    """A gridworld reward map, min-max scaled to [0, 1]: walls dark, goal 1 and goal 2 as numbered stars.

    reward: float[H, W] (NaN on walls); walls: bool[H, W], or None to draw none (the true reward ignores them);
    goals: int[2, 2] (row, col); found: how many goals are already found (those are drawn hollow).
    """
    height, width = reward.shape
    cells = np.arange(width), np.arange(height)
    fig = go.Figure()
    if walls is not None and walls.any():
        reward = np.where(walls, np.nan, reward)
        fig.add_trace(
            go.Heatmap(
                z=np.where(walls, 1.0, np.nan),
                x=cells[0],
                y=cells[1],
                colorscale=[[0.0, WALL_COLOUR], [1.0, WALL_COLOUR]],
                showscale=False,
                xgap=2,
                ygap=2,
                name="wall",
                hovertemplate="row %{y}, col %{x}: wall<extra></extra>",
            )
        )
    fig.add_trace(_reward_heatmap(*cells, reward, "row %{y}, col %{x}", xgap=2, ygap=2))
    for i, (row, col) in enumerate(np.asarray(goals)):
        done = i < found
        fig.add_trace(_goal_marker([col], [row], f"goal {i + 1}" + (" (found)" if done else ""), [str(i + 1)], done))
    _grid_axes(fig, height, width)
    fig.update_layout(showlegend=False, plot_bgcolor=FLOOR_COLOUR)
    return _layout(fig, title, 340)


def reward_field_figure(x: np.ndarray, y: np.ndarray, reward: np.ndarray, goal: np.ndarray, title: str) -> go.Figure:
    """A reward over a 2-D workspace, min-max scaled to [0, 1], with the goal as a star (reacher).

    x: float[W], y: float[H], reward: float[H, W] (NaN where unreachable), goal: float[2] (x, y).
    """
    fig = go.Figure()
    fig.add_trace(_reward_heatmap(x, y, reward, "x %{x:.2f}, y %{y:.2f}"))
    fig.add_trace(_goal_marker([goal[0]], [goal[1]], "goal", [""], False))
    fig.update_xaxes(title="fingertip x", showgrid=False, zeroline=False, constrain="domain")
    fig.update_yaxes(
        title="fingertip y", showgrid=False, zeroline=False, scaleanchor="x", scaleratio=1, constrain="domain"
    )
    fig.update_layout(showlegend=False)
    return _layout(fig, title, 460)
