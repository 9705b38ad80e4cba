"""The Rewards page's all-seeds view: every seed's recovered reward beside the true one in one grid on one
colour scale, and how close each is to the truth (Pearson correlation, EPIC distance; ``evil.reward_similarity``).

The reward maps hold each reward on a slice of the state space (Gridworld: every cell and goal stage, with the goals
fixed at the map's cells; Reacher: the fingertip positions for one goal), so the map scores are over that slice,
uniformly. The demonstrations' own states are scored only where the pipeline recorded both rewards at them
(``demo_learned``, ``demo_true`` in the reward-map file).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from evil.reward_similarity import epic_distance_state_only, pearson

SCALES = {
    "standardised": "standardised: each seed's map to mean 0, sd 1 (a reward has no fixed scale or offset)",
    "raw": "raw values, as recovered",
}
# Hollow, so the goal cell's own colour (the reward there) stays visible.
GOAL_MARKER = {"symbol": "star-open", "size": 18, "color": "white", "line": {"width": 2, "color": "white"}}


def standardise(maps: list[np.ndarray]) -> list[np.ndarray]:
    """The maps of one reward (e.g. its two goal stages) shifted and scaled together to mean 0, sd 1 over their
    finite cells, so the relation between them survives; a constant reward becomes 0."""
    finite = np.concatenate([m[np.isfinite(m)] for m in maps])
    if finite.size == 0:
        return [m.copy() for m in maps]
    sd = finite.std()
    return [(m - finite.mean()) / (sd if sd > 1e-12 * max(1.0, abs(finite.mean())) else 1.0) for m in maps]


def gridworld_panels(maps_by_seed: dict[int, dict], layout: str, scale: str) -> tuple[list[str], list[list]]:
    """(column titles, rows of maps): a row per goal stage, a column for the true reward, then one per seed.
    Walls of ``layout`` are NaN in every map."""
    any_maps = next(iter(maps_by_seed.values()))
    walls = any_maps[f"{layout}_walls"]
    columns = [("true reward", [np.where(walls, np.nan, any_maps[f"true_stage{s}"]) for s in (0, 1)])]
    for seed, maps in maps_by_seed.items():
        columns.append((f"seed {seed}", [np.where(walls, np.nan, maps[f"{layout}_stage{s}"]) for s in (0, 1)]))
    if scale == "standardised":
        columns = [(title, standardise(stages)) for title, stages in columns]
    return [t for t, _ in columns], [[stages[s] for _, stages in columns] for s in (0, 1)]


def reacher_panels(maps_by_seed: dict[int, dict], scale: str) -> tuple[list[str], list[list]]:
    any_maps = next(iter(maps_by_seed.values()))
    columns = [("true reward", any_maps["true"])] + [(f"seed {s}", m["learned"]) for s, m in maps_by_seed.items()]
    if scale == "standardised":
        columns = [(title, standardise([z])[0]) for title, z in columns]
    return [t for t, _ in columns], [[z for _, z in columns]]


def seed_grid_figure(
    titles: list[str], rows: list[list[np.ndarray]], x, y, goals: list, title: str, row_titles: list[str],
    square: bool,
) -> go.Figure:  # fmt: skip
    """One heatmap per (row, column) sharing one colour axis (one colourbar, one zmin/zmax for every panel).

    goals: per row, the (x, y) of the goal star(s) to draw on every panel of that row.
    """
    values = np.concatenate([z[np.isfinite(z)].ravel() for row in rows for z in row] or [np.zeros(1)])
    n_rows, n_cols = len(rows), len(titles)
    fig = make_subplots(
        rows=n_rows, cols=n_cols, row_titles=row_titles if n_rows > 1 else None,
        subplot_titles=titles + [""] * (n_cols * (n_rows - 1)), horizontal_spacing=0.02, vertical_spacing=0.08,
    )  # fmt: skip
    for r, row in enumerate(rows, start=1):
        for c, z in enumerate(row, start=1):
            fig.add_trace(
                go.Heatmap(z=z, x=x, y=y, coloraxis="coloraxis", name=titles[c - 1], xgap=1, ygap=1,
                           hovertemplate=f"{titles[c - 1]}<br>x %{{x}}, y %{{y}}: %{{z:.3g}}<extra></extra>"),
                row=r, col=c,
            )  # fmt: skip
            gx, gy = zip(*goals[r - 1], strict=True) if goals[r - 1] else ((), ())
            fig.add_trace(
                go.Scatter(x=list(gx), y=list(gy), mode="markers", marker=GOAL_MARKER, name="goal", hoverinfo="skip",
                           showlegend=False),
                row=r, col=c,
            )  # fmt: skip
    low, high = float(values.min()), float(values.max())
    fig.update_layout(
        title={"text": title, "x": 0.02}, height=80 + 230 * n_rows, plot_bgcolor="#3b3b3b", showlegend=False,
        coloraxis={"colorscale": "Viridis", "cmin": low, "cmax": high if high > low else low + 1.0,
                   "colorbar": {"thickness": 10, "len": 0.8}},
        margin={"l": 30, "r": 20, "t": 70, "b": 30},
    )  # fmt: skip
    fig.update_xaxes(showticklabels=False, showgrid=False, zeroline=False)
    fig.update_yaxes(showticklabels=False, showgrid=False, zeroline=False)
    for i in range(1, n_rows * n_cols + 1):
        suffix = "" if i == 1 else str(i)
        if square:
            fig.update_layout({f"yaxis{suffix}": {"scaleanchor": f"x{suffix}", "autorange": "reversed"}})
        else:
            fig.update_layout({f"yaxis{suffix}": {"scaleanchor": f"x{suffix}"}})
    return fig


def _demo_pearson(maps: dict) -> tuple[float, int]:
    if "demo_learned" not in maps:
        return float("nan"), 0
    return pearson(maps["demo_learned"], maps["demo_true"]), int(np.isfinite(maps["demo_learned"]).sum())


def _scores(learned: np.ndarray, true: np.ndarray) -> dict:
    both = np.isfinite(learned) & np.isfinite(true)
    return {
        "Pearson r, map states": pearson(learned[both], true[both]),
        "EPIC distance, map states": epic_distance_state_only(learned[both], true[both]),
        "map states": int(both.sum()),
    }


def similarity_table(env: str, method_title: str, maps_by_seed: dict[int, dict], layouts: tuple[str, ...]):
    """One row per seed (and, on Gridworld, per wall layout): Pearson r and EPIC distance of the recovered reward
    to the true one over the map's states (every cell and goal stage), and Pearson r on the demonstrations' states
    where recorded. EPIC of a reward of the next state only is the Pearson distance sqrt((1 - r) / 2) over the
    uniform coverage (``evil.reward_similarity.epic_distance_state_only``)."""
    records = []
    for seed, maps in maps_by_seed.items():
        demo_r, demo_n = _demo_pearson(maps)
        if env == "gridworld":
            for layout in layouts:
                walls = maps[f"{layout}_walls"]
                learned = np.stack([np.where(walls, np.nan, maps[f"{layout}_stage{s}"]) for s in (0, 1)])
                true = np.stack([np.where(walls, np.nan, maps[f"true_stage{s}"]) for s in (0, 1)])
                record = {"method": method_title, "seed": seed, "layout": layout, **_scores(learned, true)}
                # The demonstrations come from the train layout only.
                on_demos = layout == "train"
                record["Pearson r, demo states"] = demo_r if on_demos else float("nan")
                record["demo states"] = demo_n if on_demos else 0
                records.append(record)
        else:
            record = {"method": method_title, "seed": seed, **_scores(maps["learned"], maps["true"])}
            records.append({**record, "Pearson r, demo states": demo_r, "demo states": demo_n})
    return pd.DataFrame.from_records(records)


def mean_row(table: pd.DataFrame) -> str:
    """'Pearson r 0.81 ± 0.03, EPIC 0.31 ± 0.02 over 3 seeds' for the train layout (or the only one)."""
    rows = table[table["layout"] == "train"] if "layout" in table else table
    parts = []
    for column, name in (("Pearson r, map states", "Pearson r"), ("EPIC distance, map states", "EPIC")):
        values = rows[column].to_numpy(dtype=float)
        values = values[np.isfinite(values)]
        if values.size:
            se = values.std(ddof=1) / np.sqrt(values.size) if values.size > 1 else float("nan")
            parts.append(f"{name} {values.mean():.2f}" + (f" ± {se:.2f}" if np.isfinite(se) else ""))
    return ", ".join(parts) + f" over {len(rows)} seed(s)"
