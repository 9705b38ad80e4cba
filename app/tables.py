"""Tables of ``summary.json`` rows: mean ± standard error over seeds, the comparison matrix and the references.

Pure functions of DataFrames (as ``app.data.load_summary`` returns them); no Streamlit, no file I/O.
"""

from __future__ import annotations

import math

import pandas as pd

from app.data import (
    DYNAMICS,
    ENVS,
    GROUP_KEYS,
    METHOD_TITLES,
    METHODS,
    ONLINE_METHODS,
    REFERENCE_METHODS,
    STAGES,
    dynamics_title,
    order_key,
)

TABLE_METRICS = ("normalized_return", "return", "cross_entropy", "env_steps")
# The main comparison: its train-dynamics numbers come from the online stage, its val/test numbers from transfer.
MAIN_STAGES = ("online", "transfer")
MAIN_STAGE_FOR = {"train": "online", "val": "transfer", "test": "transfer"}
# metric -> (title, whether higher is better)
COMPARED = {"normalized_return": ("normalised return", True), "cross_entropy": ("cross-entropy (nats)", False)}
BEST_MARK = "★ "


def mean_se_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard error over seeds of the table metrics, one row per stage/env/method/variant/dynamics.

    Columns: the group keys, ``seeds``, and ``<metric>_mean`` / ``<metric>_se`` (se is NaN with one seed).
    """
    aggregations = {"seeds": ("seed", "nunique")}
    for metric in TABLE_METRICS:
        aggregations[f"{metric}_mean"] = (metric, "mean")
        aggregations[f"{metric}_se"] = (metric, "sem")
    table = rows.groupby(GROUP_KEYS, dropna=False, sort=False).agg(**aggregations).reset_index()
    keys = pd.DataFrame(
        {
            "stage": order_key(table["stage"], STAGES),
            "env": order_key(table["env"], ENVS),
            "method": order_key(table["method"], METHODS),
            "variant": table["variant"].astype(str),
            "dynamics": order_key(table["dynamics"], DYNAMICS),
        }
    )
    order = sorted(range(len(table)), key=lambda i: tuple(keys.iloc[i]))
    return table.iloc[order].reset_index(drop=True)


def format_mean_se(mean: float, se: float) -> str:
    """'0.8123 ± 0.012'; large counts with thousands separators; just the mean when se is unknown."""
    if mean is None or math.isnan(mean):
        return "—"
    if abs(mean) >= 1e4:
        text = f"{mean:,.0f}"
        return text if math.isnan(se) else f"{text} ± {se:,.0f}"
    text = f"{mean:.4g}"
    return text if math.isnan(se) else f"{text} ± {se:.2g}"


def final_numbers(rows: pd.DataFrame, env: str) -> pd.DataFrame:
    """The end-of-training rows of ``env`` as :func:`mean_se_table`, ordered by method, then dynamics (train, val,
    test).

    Train dynamics: stage "online"; validation and test dynamics: stage "transfer" (methods evil, bc, airl);
    references: stage "experts" (methods expert, random, every dynamics).
    """
    learners = rows["method"].isin(ONLINE_METHODS) & (
        ((rows["stage"] == "online") & (rows["dynamics"] == "train"))
        | ((rows["stage"] == "transfer") & rows["dynamics"].isin(("val", "test")))
    )
    references = rows["method"].isin(REFERENCE_METHODS) & (rows["stage"] == "experts")
    table = mean_se_table(rows[(rows["env"] == env) & (learners | references)])
    methods, dynamics = order_key(table["method"], METHODS), order_key(table["dynamics"], DYNAMICS)
    order = sorted(range(len(table)), key=lambda i: (methods[i], dynamics[i]))
    return table.iloc[order].reset_index(drop=True)


def column_label(stage: str, method: str, variant: str) -> str:
    """A comparison column: 'EvIL' for the main stages, 'EvIL · offline 2a' for any other stage or variant."""
    parts = [METHOD_TITLES.get(method, method)]
    extra = " ".join(p for p in ("" if stage in MAIN_STAGES else stage, variant or "") if p)
    return f"{parts[0]} · {extra}" if extra else parts[0]


def comparison_cells(rows: pd.DataFrame) -> pd.DataFrame:
    """One cell per (env, dynamics, column) of the learners (every method but the references), as
    :func:`mean_se_table` plus ``column`` (see :func:`column_label`), in env, dynamics, column order.

    For the main stages the train cell is the online stage's and the val/test cells the transfer stage's; where
    that stage has no rows for a cell, the other main stage's rows stand in (its ``stage`` says which)."""
    table = mean_se_table(rows[~rows["method"].isin(REFERENCE_METHODS)])
    if table.empty:
        return table.assign(column=pd.Series(dtype=str))
    table["variant"] = table["variant"].fillna("").astype(str)
    main = table["stage"].isin(MAIN_STAGES)
    preferred = table["stage"] == table["dynamics"].map(MAIN_STAGE_FOR)
    cell = ["env", "method", "variant", "dynamics"]
    has_preferred = (main & preferred).groupby([table[k] for k in cell]).transform("any")
    table = table[~main | preferred | ~has_preferred].copy()
    table["column"] = [column_label(*k) for k in zip(table["stage"], table["method"], table["variant"], strict=True)]
    columns = column_order(table)
    rank = {c: i for i, c in enumerate(columns)}
    keys = list(zip(order_key(table["env"], ENVS), order_key(table["dynamics"], DYNAMICS), strict=True))
    order = sorted(range(len(table)), key=lambda i: (*keys[i], rank[table["column"].iloc[i]]))
    return table.iloc[order].reset_index(drop=True)


def column_order(cells: pd.DataFrame) -> list[str]:
    """Main-stage columns first (methods in contract order), then the other stages' in contract order."""
    firsts = cells.drop_duplicates("column")
    keys = {
        c: (s not in MAIN_STAGES, order_key(pd.Series([s]), STAGES)[0], order_key(pd.Series([m]), METHODS)[0], v)
        for c, s, m, v in zip(firsts["column"], firsts["stage"], firsts["method"], firsts["variant"], strict=True)
    }
    return sorted(keys, key=keys.get)


def cell_text(mean: float, se: float, seeds: int) -> str:
    """'0.8123 ± 0.012 (n=3)', '—' where not measured."""
    text = format_mean_se(mean, se)
    return text if text == "—" else f"{text} (n={seeds})"


def comparison_matrix(cells: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Rows env × dynamics, one column per learner (:func:`column_order`), cells 'mean ± se (n=seeds)'; the best
    mean of each row (highest normalised return, lowest cross-entropy) is prefixed with ``BEST_MARK``."""
    higher = COMPARED[metric][1]
    columns = column_order(cells)
    lines = []
    for (_env, _dyn), group in cells.groupby([cells["env"], cells["dynamics"]], sort=False):
        means = group.set_index("column")[f"{metric}_mean"].dropna()
        best = (means.idxmax() if higher else means.idxmin()) if len(means) > 1 else None
        line = {"env": group["env"].iloc[0], "dynamics": dynamics_title(group["dynamics"].iloc[0])}
        for column in columns:
            found = group[group["column"] == column]
            if found.empty:
                line[column] = ""
                continue
            row = found.iloc[0]
            text = cell_text(row[f"{metric}_mean"], row[f"{metric}_se"], int(row["seeds"]))
            line[column] = BEST_MARK + text if column == best else text
        lines.append(line)
    return pd.DataFrame(lines, columns=["env", "dynamics", *columns])


def references_table(rows: pd.DataFrame) -> pd.DataFrame:
    """The experts stage's expert and random rows: per env × dynamics their return and cross-entropy."""
    table = mean_se_table(rows[rows["method"].isin(REFERENCE_METHODS) & (rows["stage"] == "experts")])
    lines = []
    for (_env, _dyn), group in table.groupby([table["env"], table["dynamics"]], sort=False):
        line = {"env": group["env"].iloc[0], "dynamics": dynamics_title(group["dynamics"].iloc[0])}
        for method in REFERENCE_METHODS:
            found = group[group["method"] == method]
            for metric, title in (("return", "return"), ("cross_entropy", "cross-entropy (nats)")):
                if found.empty:
                    line[f"{method}: {title}"] = ""
                else:
                    row = found.iloc[0]
                    line[f"{method}: {title}"] = cell_text(row[f"{metric}_mean"], row[f"{metric}_se"], row["seeds"])
        lines.append(line)
    return pd.DataFrame(lines)
