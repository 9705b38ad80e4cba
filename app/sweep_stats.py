"""A metric of the per-seed result rows against a param over the runs of a sweep: mean ± standard error over
seeds at each param value, one series per setting of the other changed params. Pure (no Streamlit)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.graph_objects as go

from app.data import DYNAMICS, METHOD_TITLES, METHODS, STAGES
from app.sweeps import SEED_PARAMS, Run, param_text

GROUP = ("stage", "env", "method", "variant", "dynamics")
SERIES_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def group_label(group: tuple) -> str:
    stage, env, method, variant, dynamics = group
    parts = [stage, env, METHOD_TITLES.get(method, method)] + ([variant] if variant else []) + [dynamics]
    return " · ".join(str(p) for p in parts)


def _rank(value, order: tuple) -> tuple:
    return (order.index(value) if value in order else len(order), str(value))


def result_groups(rows_by_rev: dict[str, pd.DataFrame]) -> list[tuple]:
    """Every (stage, env, method, variant, dynamics) any run has rows for, in contract order."""
    groups = set()
    for frame in rows_by_rev.values():
        if len(frame):
            keys = frame[list(GROUP)].astype(object).where(frame[list(GROUP)].notna(), "")
            groups.update(map(tuple, keys.itertuples(index=False)))
    return sorted(groups, key=lambda g: (_rank(g[0], STAGES), str(g[1]), _rank(g[2], METHODS), str(g[3]),
                                         _rank(g[4], DYNAMICS)))  # fmt: skip


def seed_values(frame: pd.DataFrame, group: tuple, metric: str) -> pd.DataFrame:
    """The rows of ``group``: columns seed, value (finite values only)."""
    if not len(frame) or metric not in frame:
        return pd.DataFrame({"seed": [], "value": []})
    keys = frame[list(GROUP)].astype(object).where(frame[list(GROUP)].notna(), "")
    match = (keys == pd.Series(group, index=list(GROUP))).all(axis=1)
    values = pd.to_numeric(frame.loc[match, metric], errors="coerce")
    picked = pd.DataFrame({"seed": frame.loc[match, "seed"], "value": values})
    return picked[np.isfinite(picked["value"])]


def varying_group(runs: list[Run], rows_by_rev: dict[str, pd.DataFrame], groups: list[tuple], metric: str) -> int:
    """Index of the first group whose seeds' values differ between runs (what the sweep changed), else 0."""
    for i, group in enumerate(groups):
        seen = {tuple(seed_values(rows_by_rev[r.rev], group, metric)["value"].round(12)) for r in runs}
        if len(seen - {()}) > 1:
            return i
    return 0


def series_label(run: Run, others: list[str]) -> str:
    return ", ".join(f"{k}={param_text(run.params.get(k))}" for k in others) or "all runs"


def sweep_points(
    runs: list[Run], rows_by_rev: dict[str, pd.DataFrame], param: str, changed: list[str], group: tuple, metric: str
) -> pd.DataFrame:
    """One row per (series, param value): mean, se (NaN for one value), n values, the seeds and runs pooled.

    A series is one setting of the changed params other than ``param`` and the seed params (so a sweep over
    seeds pools into error bars, and a grid sweep over two params gives one line per value of the second).
    """
    others = [k for k in changed if k != param and k not in SEED_PARAMS]
    pooled: dict[tuple[str, str], dict] = {}
    for run in runs:
        values = seed_values(rows_by_rev.get(run.rev, pd.DataFrame()), group, metric)
        if not len(values):
            continue
        raw = run.params.get(param)
        entry = pooled.setdefault(
            (series_label(run, others), param_text(raw)), {"raw": raw, "values": [], "seeds": [], "runs": []}
        )
        entry["values"].extend(values["value"].tolist())
        entry["seeds"].extend(int(s) for s in values["seed"])
        entry["runs"].append(run.label)
    records = []
    for (series, x_text), entry in pooled.items():
        values = np.asarray(entry["values"], dtype=float)
        se = values.std(ddof=1) / np.sqrt(len(values)) if len(values) > 1 else np.nan
        records.append(
            {
                "series": series, "x": entry["raw"], "x_text": x_text, "mean": values.mean(), "se": se,
                "n": len(values), "seeds": sorted(set(entry["seeds"])), "runs": ", ".join(entry["runs"]),
                "values": values.tolist(),
            }
        )  # fmt: skip
    frame = pd.DataFrame.from_records(records, columns=["series", "x", "x_text", "mean", "se", "n", "seeds", "runs",
                                                        "values"])  # fmt: skip
    numeric = numeric_axis(frame)
    order = frame["x"].astype(float) if numeric else frame["x_text"]
    return frame.assign(_o=order.to_numpy()).sort_values(["series", "_o"]).drop(columns="_o").reset_index(drop=True)


def numeric_axis(points: pd.DataFrame) -> bool:
    return len(points) > 0 and all(
        isinstance(x, int | float) and not isinstance(x, bool) and np.isfinite(x) for x in points["x"]
    )


def sweep_figure(points: pd.DataFrame, param: str, metric_title: str, title: str) -> go.Figure:
    """Mean ± standard error (error bars) per param value, a line per series, each seed's value as a faint dot."""
    numeric = numeric_axis(points)
    fig = go.Figure()
    for i, (series, frame) in enumerate(points.groupby("series", sort=False)):
        colour = SERIES_COLOURS[i % len(SERIES_COLOURS)]
        x = frame["x"].astype(float) if numeric else frame["x_text"]
        dots_x = [xv for xv, vals in zip(x, frame["values"], strict=True) for _ in vals]
        fig.add_trace(
            go.Scatter(
                x=dots_x, y=[v for vals in frame["values"] for v in vals], mode="markers", name=f"{series}: each seed",
                marker={"color": colour, "size": 6, "opacity": 0.35}, legendgroup=series, showlegend=False,
                hovertemplate="%{y:.4g}<extra>one seed</extra>",
            )
        )  # fmt: skip
        fig.add_trace(
            go.Scatter(
                x=x, y=frame["mean"], mode="lines+markers", name=series, legendgroup=series,
                line={"color": colour, "width": 2}, marker={"size": 9},
                error_y={"type": "data", "array": np.nan_to_num(frame["se"].to_numpy(float)), "visible": True},
                customdata=np.stack([frame["se"].to_numpy(float), frame["n"], frame["runs"]], axis=-1),
                hovertemplate=(f"{param} = %{{x}}<br>%{{y:.4g}} ± %{{customdata[0]:.2g}} (n=%{{customdata[1]}})"
                               "<br>%{customdata[2]}<extra></extra>"),
            )
        )  # fmt: skip
    fig.update_xaxes(title=param, showgrid=True, gridcolor="#eee", type="linear" if numeric else "category")
    fig.update_yaxes(title=metric_title, showgrid=True, gridcolor="#eee")
    fig.update_layout(
        title={"text": title, "x": 0.02}, height=420, plot_bgcolor="white", margin={"l": 50, "r": 20, "t": 50, "b": 80},
        legend={"orientation": "h", "yref": "container", "y": 0.0, "yanchor": "bottom"},
    )  # fmt: skip
    return fig
