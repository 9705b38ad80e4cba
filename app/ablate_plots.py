"""Tables and plotly figures of the Ablations page (issue 16): every setting beside the reference, the ES mean's
fitness beside the true and the null reward's, the ES-gradient cosine beside chance, shaped beside unshaped.
Pure: no Streamlit, no file I/O (the inputs are what ``app.ablate_files`` returns)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from app.ablate_files import REFERENCE
from app.curve_files import curve_stats
from app.data import dynamics_title
from app.plots import BOUND_COLOUR, DYNAMICS_COLOURS, NULL_COLOUR, _layout, _rgba
from app.tables import format_mean_se

REFERENCE_MARK = "★ "
METRICS = {"normalized_return": "normalised return", "cross_entropy": "cross-entropy"}
SETTING_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")
SHAPING_STYLE = {"none": ("unshaped (Φ = 0)", BOUND_COLOUR), "evolved": ("shaped (evolved Φ)", "#1f77b4")}
POPULATION_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b")


def label(setting: str, reference: str | None = REFERENCE) -> str:
    """The setting's name, the reference's marked with ``REFERENCE_MARK``."""
    return f"{REFERENCE_MARK}{setting}" if setting == reference else setting


def mean_se(values) -> tuple[float, float, int]:
    """(mean, standard error, n) over the finite values; se NaN below two values, mean NaN with none."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return math.nan, math.nan, 0
    se = float(x.std(ddof=1) / np.sqrt(x.size)) if x.size > 1 else math.nan
    return float(x.mean()), se, int(x.size)


def group_settings(metrics: dict[str, dict], group: str, reference: str | None) -> list[str]:
    """The reference (when loaded), then the group's settings by name."""
    members = sorted(s for s, m in metrics.items() if m["group"] == group and s != reference)
    return ([reference] if reference in metrics else []) + members


def final_stats(metrics: dict[str, dict], settings: list[str]) -> pd.DataFrame:
    """Long table ``setting, dynamics, metric, mean, se, seeds`` of the judged numbers over seeds, in the order of
    ``settings`` and of the contract's dynamics."""
    rows = []
    for setting in settings:
        judged = metrics[setting]["judged"]
        for dyn in [d for d in ("train", "val", "test") if d in set(judged["dynamics"])]:
            block = judged[judged["dynamics"] == dyn]
            for metric in METRICS:
                mean, se, n = mean_se(block[metric])
                rows.append({"setting": setting, "dynamics": dyn, "metric": metric, "mean": mean, "se": se, "seeds": n})
    return pd.DataFrame.from_records(rows, columns=["setting", "dynamics", "metric", "mean", "se", "seeds"])


def _roles(roles: dict) -> str:
    return " · ".join(f"{k.replace('_', ' ')} {v}" for k, v in roles.items())


def final_table(metrics: dict[str, dict], group: str, settings: list[str], reference: str | None) -> pd.DataFrame:
    """One row per setting: its role in ``group`` and all its roles, budget rule, generations and planned PPO
    updates beside the reference's, the over-budget flag, and each dynamics' normalised return and cross-entropy
    as 'mean ± se' over seeds."""
    stats = final_stats(metrics, settings).set_index(["setting", "metric", "dynamics"])
    dynamics = list(dict.fromkeys(stats.index.get_level_values("dynamics")))
    order = [d for d in ("train", "val", "test") if d in dynamics]
    rows = []
    for setting in settings:
        m = metrics[setting]
        row = {
            "setting": label(setting, reference),
            "role": m["roles"].get(group, "?"),
            "roles": _roles(m["roles"]),
            "budget": m["budget"],
            "seeds": int(m["judged"]["seed"].nunique()),
            "generations": m["generations"],
            "reference's generations": m["reference_generations"],
            "PPO updates": m["planned_updates"],
            "reference's updates": m["reference_updates"],
            "× reference": round(m["planned_updates"] / m["reference_updates"], 2) if m["reference_updates"] else None,
            "over budget": "⚠ over budget" if m["over_budget"] else "",
        }
        for metric, title in METRICS.items():
            for dyn in order:
                key = (setting, metric, dyn)
                cell = format_mean_se(stats.loc[key, "mean"], stats.loc[key, "se"]) if key in stats.index else "—"
                row[f"{title} ({dynamics_title(dyn)})"] = cell
        rows.append(row)
    return pd.DataFrame.from_records(rows)


def final_figure(stats: pd.DataFrame, metric: str, title: str, reference: str | None) -> go.Figure:
    """Bars of ``metric`` per setting (x) and dynamics (colour), ± se error bars; the reference's bars hatched and
    its test mean drawn across as a dotted line."""
    shown = stats[(stats["metric"] == metric) & stats["mean"].notna()]
    settings = list(dict.fromkeys(shown["setting"]))
    fig = go.Figure()
    for dyn in [d for d in ("train", "val", "test") if d in set(shown["dynamics"])]:
        bars = shown[shown["dynamics"] == dyn].set_index("setting").reindex(settings)
        fig.add_trace(
            go.Bar(
                x=[label(s, reference) for s in settings],
                y=bars["mean"].to_numpy(dtype=float),
                error_y={"type": "data", "array": np.nan_to_num(bars["se"].to_numpy(dtype=float))},
                name=dynamics_title(dyn),
                marker={
                    "color": DYNAMICS_COLOURS.get(dyn, BOUND_COLOUR),
                    "pattern": {"shape": ["/" if s == reference else "" for s in settings]},
                },
                customdata=np.stack([bars["se"].to_numpy(dtype=float), bars["seeds"].to_numpy(dtype=float)], -1),
                hovertemplate=f"%{{x}}, {dynamics_title(dyn)}<br>%{{y:.4g}} ± %{{customdata[0]:.2g}}"
                " (n=%{customdata[1]})<extra></extra>",
            )
        )
    ref = shown[(shown["setting"] == reference) & (shown["dynamics"] == "test")]
    if len(ref):
        fig.add_hline(
            y=float(ref["mean"].iloc[0]), line_dash="dot", line_color="#555", annotation_text="reference, test"
        )
    fig.update_layout(barmode="group")
    fig.update_yaxes(title=METRICS[metric], showgrid=True, gridcolor="#eee")
    return _layout(fig, title, 380)


def _line(x, y, name: str, colour: str, dash: str, group: str, se=None, width: int = 2) -> go.Scatter:
    extra = {}
    if se is not None:
        extra = {
            "customdata": np.asarray(se, dtype=float),
            "hovertemplate": f"{name}<br>%{{x:,}}<br>%{{y:.4g}} ± %{{customdata:.2g}}<extra></extra>",
        }
    return go.Scatter(
        x=x,
        y=y,
        mode="lines",
        name=name,
        legendgroup=group,
        line={"color": colour, "dash": dash, "width": width},
        **extra,
    )


def _band(stats: pd.DataFrame, name: str, colour: str, group: str) -> go.Scatter:
    x, mean = stats["x"].to_numpy(dtype=float), stats["mean"].to_numpy(dtype=float)
    se = np.nan_to_num(stats["se"].to_numpy(dtype=float))
    return go.Scatter(
        x=np.concatenate([x, x[::-1]]),
        y=np.concatenate([mean + se, (mean - se)[::-1]]),
        mode="lines",
        name=f"{name} ± se",
        fill="toself",
        fillcolor=_rgba(colour, 0.2),
        line={"width": 0},
        legendgroup=group,
        showlegend=False,
        hoverinfo="skip",
    )


def _stats(frame: pd.DataFrame, column: str) -> pd.DataFrame | None:
    if column not in frame or not frame[column].notna().any():
        return None
    return curve_stats(frame, column, x="env_steps")


def colours(settings: list[str]) -> dict[str, str]:
    return {s: SETTING_COLOURS[i % len(SETTING_COLOURS)] for i, s in enumerate(settings)}


def fitness_figure(curves: dict[str, pd.DataFrame], palette: dict[str, str], reference: str | None) -> go.Figure:
    """Per setting: the ES mean's fitness (solid, ± se band over seeds), the true reward's agent at the same k
    (dashed: the bound) and the null reward's (dotted), against env steps."""
    fig = go.Figure()
    for setting, frame in curves.items():
        name, colour = label(setting, reference), palette[setting]
        stats = _stats(frame, "cross_entropy")
        if stats is not None:
            fig.add_trace(_band(stats, f"{name}: ES mean", colour, setting))
            fig.add_trace(_line(stats["x"], stats["mean"], f"{name}: ES mean", colour, "solid", setting, stats["se"]))
        for column, what, dash in (("true_fitness", "true reward", "dash"), ("null_fitness", "null reward", "dot")):
            stats = _stats(frame, column)
            if stats is not None:
                fig.add_trace(_line(stats["x"], stats["mean"], f"{name}: {what}", colour, dash, setting, stats["se"]))
    fig.update_xaxes(title="env steps", showgrid=True, gridcolor="#eee")
    fig.update_yaxes(title="fitness: cross-entropy on the demos (nats)", showgrid=True, gridcolor="#eee")
    return _layout(fig, "Fitness over training: the ES mean beside the true and the null reward", 420)


def spread_figure(curves: dict[str, pd.DataFrame], palette: dict[str, str], reference: str | None) -> go.Figure:
    """Per setting: the members' fitness standard deviation within a generation (mean ± se over seeds)."""
    fig = go.Figure()
    for setting, frame in curves.items():
        stats = _stats(frame, "fitness_std")
        if stats is None:
            continue
        name = label(setting, reference)
        fig.add_trace(_band(stats, name, palette[setting], setting))
        fig.add_trace(_line(stats["x"], stats["mean"], name, palette[setting], "solid", setting, stats["se"]))
    fig.add_hline(y=0.0, line_color="#999")
    fig.update_xaxes(title="env steps", showgrid=True, gridcolor="#eee")
    fig.update_yaxes(title="members' fitness sd (nats)", showgrid=True, gridcolor="#eee")
    return _layout(fig, "Members' spread (0: the population has no signal to rank)", 380)


def margin_figure(curves: dict[str, pd.DataFrame], palette: dict[str, str], reference: str | None) -> go.Figure:
    """Per setting: null_fitness - cross_entropy (solid, ± se) beside null_fitness - true_fitness (dashed: the margin
    the true reward reaches at the same k), with 0 (no better than R = 0) drawn across."""
    fig = go.Figure()
    for setting, frame in curves.items():
        if "null_fitness" not in frame:
            continue
        name, colour = label(setting, reference), palette[setting]
        margins = frame.assign(margin=frame["null_fitness"] - frame["cross_entropy"])
        stats = _stats(margins, "margin")
        if stats is not None:
            fig.add_trace(_band(stats, f"{name}: ES mean", colour, setting))
            fig.add_trace(_line(stats["x"], stats["mean"], f"{name}: ES mean", colour, "solid", setting, stats["se"]))
        if "true_fitness" in frame:
            stats = _stats(frame.assign(margin=frame["null_fitness"] - frame["true_fitness"]), "margin")
            if stats is not None:
                trace = _line(stats["x"], stats["mean"], f"{name}: true reward", colour, "dash", setting, stats["se"])
                fig.add_trace(trace)
    fig.add_hline(y=0.0, line_dash="dot", line_color=NULL_COLOUR, annotation_text="0: no better than R = 0")
    fig.update_xaxes(title="env steps", showgrid=True, gridcolor="#eee")
    fig.update_yaxes(title="null fitness − fitness (nats)", showgrid=True, gridcolor="#eee")
    return _layout(fig, "Margin over the null reward (above 0: the reward teaches more than R = 0)", 380)


def signal_figure(signal: dict, pairs: pd.DataFrame | None) -> go.Figure:
    """The cosine between two independent ES-gradient estimates against the inner-loop length k, one line per
    population (mean ± se over pairs; each pair a faint point), beside the chance band ±1/sqrt(dim) around 0."""
    cells = signal["cells"]
    chance = signal["chance_cosine_sd"]
    ks = cells["k"].to_numpy(dtype=float)
    low, high = ks.min() / 1.3, ks.max() * 1.3
    fig = go.Figure()
    fig.add_trace(
        go.Scatter(
            x=[low, high, high, low],
            y=[-chance, -chance, chance, chance],
            mode="lines",
            fill="toself",
            fillcolor="rgba(127, 127, 127, 0.2)",
            line={"width": 0},
            name="chance: 0 ± 1/√dim",
            hoverinfo="skip",
        )
    )
    fig.add_trace(
        go.Scatter(
            x=[low, high], y=[0.0, 0.0], mode="lines", name="no signal (0)", line={"color": "#777", "dash": "dot"}
        )
    )
    for i, (population, cell) in enumerate(cells.groupby("population", sort=True)):
        colour = POPULATION_COLOURS[i % len(POPULATION_COLOURS)]
        name = f"population {population}"
        if pairs is not None:
            own = pairs[pairs["population"] == population]
            fig.add_trace(
                go.Scatter(
                    x=own["k"],
                    y=own["cosine"],
                    mode="markers",
                    name=f"{name}: pairs",
                    legendgroup=name,
                    showlegend=False,
                    marker={"color": _rgba(colour, 0.35), "size": 6},
                    hovertemplate=f"{name}<br>k %{{x}}: cosine %{{y:.3f}}<extra></extra>",
                )
            )
        fig.add_trace(
            go.Scatter(
                x=cell["k"],
                y=cell["cosine_mean"],
                error_y={"type": "data", "array": np.nan_to_num(cell["cosine_se"].to_numpy(dtype=float))},
                mode="lines+markers",
                name=name,
                legendgroup=name,
                line={"color": colour, "width": 2},
                customdata=np.stack([cell["cosine_se"], cell["pairs"]], -1),
                hovertemplate=f"{name}<br>k %{{x}}: %{{y:.3f}} ± %{{customdata[0]:.2g}}"
                " (%{customdata[1]} pairs)<extra></extra>",
            )
        )
    fig.update_xaxes(title="inner-loop length k (PPO updates, log axis)", type="log", tickvals=sorted(set(ks)))
    fig.update_yaxes(title="cosine between two gradient estimates", showgrid=True, gridcolor="#eee")
    return _layout(fig, "ES-gradient signal against k, beside chance", 420)


def signal_table(signal: dict) -> pd.DataFrame:
    cells = signal["cells"]
    return pd.DataFrame(
        {
            "population": cells["population"],
            "k": cells["k"],
            "pairs": cells["pairs"],
            "cosine (mean ± se)": [
                format_mean_se(m, s) for m, s in zip(cells["cosine_mean"], cells["cosine_se"], strict=True)
            ],
            "cosine sd": cells["cosine_sd"].round(3),
            "chance sd": round(signal["chance_cosine_sd"], 3),
            "gradient norm (mean ± sd)": [
                format_mean_se(m, s) for m, s in zip(cells["norm_mean"], cells["norm_sd"], strict=True)
            ],
        }
    )


def shaping_figure(curves: pd.DataFrame, threshold: float, title: str) -> go.Figure:
    """Normalised true return against env steps, unshaped (Φ = 0) beside shaped (the evolved Φ): each seed faint,
    the mean over seeds bold; the threshold dashed across."""
    fig = go.Figure()
    for shaping, (name, colour) in SHAPING_STYLE.items():
        own = curves[curves["shaping"] == shaping]
        if own.empty:
            continue
        for seed, run in own.groupby("seed", sort=True):
            fig.add_trace(
                go.Scatter(
                    x=run["env_steps"],
                    y=run["normalized_return"],
                    mode="lines",
                    name=f"{name}, seed {seed}",
                    legendgroup=shaping,
                    showlegend=False,
                    line={"color": _rgba(colour, 0.3), "width": 1},
                    hovertemplate=f"{name}, seed {seed}<br>%{{x:,}}: %{{y:.3f}}<extra></extra>",
                )
            )
        mean = own.groupby("env_steps", sort=True)["normalized_return"].mean()
        fig.add_trace(
            go.Scatter(
                x=mean.index.to_numpy(dtype=float),
                y=mean.to_numpy(dtype=float),
                mode="lines",
                name=name,
                legendgroup=shaping,
                line={"color": colour, "width": 3},
                hovertemplate=f"{name}, mean over seeds<br>%{{x:,}}: %{{y:.3f}}<extra></extra>",
            )
        )
    fig.add_hline(y=threshold, line_dash="dash", line_color="#2ca02c", annotation_text=f"threshold {threshold:g}")
    fig.update_xaxes(title="env steps (per agent)", showgrid=True, gridcolor="#eee")
    fig.update_yaxes(title="normalised true return", showgrid=True, gridcolor="#eee")
    return _layout(fig, title, 380)


def _steps(value: float) -> str:
    return "never" if not math.isfinite(value) else f"{value:,.0f}"


def steps_table(steps: pd.DataFrame, threshold: float) -> pd.DataFrame:
    """Per dynamics and seed: env steps to ``threshold`` unshaped and shaped ('never': not reached), their ratio
    (shaped / unshaped, below 1: shaping is faster) and the final normalised returns."""
    order = {d: i for i, d in enumerate(("train", "val", "test"))}
    shown = steps.sort_values(["dynamics", "seed"], key=lambda c: c.map(order) if c.name == "dynamics" else c)
    return pd.DataFrame(
        {
            "dynamics": [dynamics_title(d) for d in shown["dynamics"]],
            "seed": shown["seed"].to_numpy(),
            f"steps to {threshold:g}, unshaped": [_steps(v) for v in shown["steps_unshaped"]],
            f"steps to {threshold:g}, shaped": [_steps(v) for v in shown["steps_shaped"]],
            "ratio (shaped / unshaped)": [f"{v:.3f}" if math.isfinite(v) else "—" for v in shown["ratio"]],
            "final, unshaped": shown["final_unshaped"].round(3).to_numpy(),
            "final, shaped": shown["final_shaped"].round(3).to_numpy(),
        }
    )


def search_figure(search: pd.DataFrame, title: str) -> go.Figure:
    """The Φ search per seed: the ES mean's area under its learning curve, and the members' spread, per
    generation (lower area is better: the measure is a cost)."""
    fig = make_subplots(rows=1, cols=2, subplot_titles=["mean Φ's area (lower is better)", "members' sd"])
    for i, (seed, run) in enumerate(search.groupby("seed", sort=True)):
        colour = SETTING_COLOURS[i % len(SETTING_COLOURS)]
        for col, column in enumerate(("mean_area", "fitness_std"), start=1):
            fig.add_trace(
                go.Scatter(
                    x=run["generation"],
                    y=run[column],
                    mode="lines+markers",
                    name=f"seed {seed}",
                    legendgroup=str(seed),
                    showlegend=col == 1,
                    line={"color": colour},
                ),
                row=1,
                col=col,
            )
    fig.update_xaxes(title="generation")
    return _layout(fig, title, 320)
