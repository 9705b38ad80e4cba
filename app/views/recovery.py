"""Environment recovery (issue 14): the environment parameters EvIL recovered from demonstrations, each beside its
truth and its initial value. Point mass: the goal and the obstacle (underspecified/{obstacle,no-obstacle}/);
CartPole: gravity (gravity/cartpole/)."""

import numpy as np
import pandas as pd
import streamlit as st

from app import data
from app import recovery_files as rf
from app import recovery_plots as rp

st.title("Environment recovery")
st.caption(
    "The environment parameters the ES recovered from the expert's demonstrations, each beside its truth and "
    "the value the search started from. Errors are |estimate - truth|; the mean is over seeds, ± its standard "
    "error."
)

if not rf.any_run():
    st.info(
        f"Environment recovery: not run yet (no `underspecified/` or `gravity/` results in `{data.results_dir()}`). "
        f"Make them with `{rf.repro_all()}`.",
        icon=":material/hourglass_empty:",
    )
    st.stop()


def tables(experiment: str) -> dict:
    """The per-seed table (truth / initial / estimate / error) and the mean ± se per parameter."""
    recovered = rf.load_recovered(experiment)
    seeds = recovered["seeds"].rename(columns={"init": "initial", "abs_error": "abs error", "rel_error": "rel error"})[
        ["param", "seed", "truth", "initial", "estimate", "abs error", "rel error", "low", "high"]
    ]
    st.markdown("**Per seed**")
    st.dataframe(seeds, hide_index=True, key=f"rc-{experiment}-seeds")
    inits = recovered["seeds"].groupby("param", sort=False)["init"]
    mean = recovered["mean"].copy()
    mean["initial"] = mean["param"].map(inits.mean())
    mean["seeds"] = mean["param"].map(recovered["seeds"].groupby("param")["seed"].nunique())
    mean["estimate (mean ± se)"] = [f"{m:.4g} ± {'n/a' if s is None or np.isnan(s) else f'{s:.2g}'}"
                                    for m, s in zip(mean["estimate"], mean["se"], strict=True)]  # fmt: skip
    mean = mean.rename(columns={"abs_error": "abs error of the mean"})
    st.markdown("**Mean over seeds**")
    columns = ["param", "seeds", "truth", "initial", "estimate (mean ± se)", "abs error of the mean"]
    st.dataframe(mean[columns], hide_index=True, key=f"rc-{experiment}-mean")
    if mean["truth"].isna().any():
        unknown = ", ".join(mean.loc[mean["truth"].isna(), "param"])
        st.caption(f"No truth for {unknown}: the demonstrations had no such thing to recover (shown as empty).")
    return recovered


def estimate_chart(experiment: str, recovered: dict | None) -> None:
    """Each parameter's ES mean over generations (trajectory.csv), one line per seed, truth and initial value."""
    frame = rf.load_trajectory(experiment)
    params = [c for c in frame.columns if c not in ("seed", "generation", "mean_fitness")]
    param = (
        st.radio("Parameter", params, horizontal=True, key=f"rc-{experiment}-param") if len(params) > 1 else params[0]
    )
    truth = init = None
    if recovered is not None and param in recovered["params"]:
        rows = recovered["seeds"][recovered["seeds"]["param"] == param]
        truth = rows["truth"].dropna().iloc[0] if rows["truth"].notna().any() else None
        init = float(rows["init"].mean())
    title = f"{rf.EXPERIMENTS[experiment][2]}: {param} over generations (the ES mean), per seed"
    st.plotly_chart(rp.estimate_figure(frame, param, truth, init, title), width="stretch", key=f"rc-{experiment}-traj")
    if recovered is None:
        note = "No truth or initial value drawn: they come from recovered.json, which could not be read."
    elif truth is None:
        note = f"No truth for {param} (the demonstrations had none); dotted grey: the value the search started from."
    else:
        note = "Black: the truth; dotted grey: the value the search started from."
    st.caption(note)


def arena_section(experiment: str) -> None:
    arena = rf.load_arena(experiment)
    seeds = [int(s) for s in arena["seeds"]]
    generations = arena["history"].shape[1]
    left, right = st.columns([1, 2])
    with left:
        seed = st.selectbox("Seed", seeds, key=f"rc-{experiment}-seed")
    with right:
        # The generation count is part of the key: a rerun with fewer generations gets a fresh slider.
        generation = st.slider(
            "Generation (0: the initial value)", 0, generations, generations, key=f"rc-{experiment}-gen-{generations}"
        )
    index = seeds.index(seed)
    recovered = arena["inits"] if generation == 0 else arena["history"][index, generation - 1]
    has_obstacle = arena["obstacle_true"][2] > 0
    if not has_obstacle:
        st.warning(
            "These demonstrations had no obstacle: there is no true obstacle to compare with. Drawn: the recovered "
            "one, and where the expert goes (an obstacle anywhere the expert never visits explains the demos).",
            icon=":material/info:",
        )
    title = f"{rf.EXPERIMENTS[experiment][2]}: seed {seed}, generation {generation} of {generations}"
    st.plotly_chart(rp.arena_figure(arena, index, generation, title), width="stretch", key=f"rc-{experiment}-arena")
    inside = rf.fraction_inside(arena["demo_xy"], *recovered[2:])
    st.caption(
        "Grey: the expert's demonstrations the stage learned from. Red: the truth (filled circle, star); dotted grey: "
        f"the initial value; blue dashed: the ES mean at generation {generation}. "
        f"{100 * inside:.1f}% of the demonstrations' positions lie inside the recovered obstacle."
    )
    values = pd.DataFrame(
        {
            "param": rf.POINTMASS_PARAMS,
            "truth": [*arena["goal_true"], *(arena["obstacle_true"] if has_obstacle else (np.nan,) * 2 + (0.0,))],
            "initial": arena["inits"],
            f"generation {generation}": recovered,
            "final": arena["estimates"][index],
        }
    )
    st.dataframe(values, hide_index=True, key=f"rc-{experiment}-values")

    final = arena["estimates"][index]
    learned = arena["reward_learned"][index]
    both = np.concatenate([arena["reward_true"].ravel(), learned.ravel()])
    zrange = (float(both.min()), float(both.max()))
    name = rf.EXPERIMENTS[experiment][2]
    panels = [
        (f"{name}: true reward", arena["reward_true"], None, "true"),
        (f"{name}: recovered reward, seed {seed} (final)", learned, final, "learned"),
    ]
    if not has_obstacle:
        panels.append((f"{name}: where the expert goes, recovered obstacle of seed {seed}", None, final, "visits"))
    for column, (panel, field, drawn, tag) in zip(st.columns(len(panels)), panels, strict=True):
        with column:
            if field is None:
                fig = rp.visits_figure(arena, drawn, 24, panel)
            else:
                fig = rp.field_figure(arena["grid_x"], arena["grid_y"], field, zrange, arena, drawn, panel)
            st.plotly_chart(fig, width="stretch", key=f"rc-{experiment}-{tag}")
    st.caption(
        "The reward over the arena (the goal-distance field), true and recovered, on one colour scale "
        f"({zrange[0]:.3g} to {zrange[1]:.3g})."
    )


def experiment_section(experiment: str) -> None:
    st.caption(f"`{rf.folder(experiment)}`, made by `{rf.command(experiment)}`.")
    recovered = None
    with data.show_problems():
        recovered = tables(experiment)
    if experiment != "cartpole":
        with data.show_problems():
            arena_section(experiment)
    with data.show_problems():
        estimate_chart(experiment, recovered)


for tab, experiment in zip(st.tabs([t for _, _, t in rf.EXPERIMENTS.values()]), rf.EXPERIMENTS, strict=True):
    with tab:
        experiment_section(experiment)
