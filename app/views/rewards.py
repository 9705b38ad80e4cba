"""Rewards: the rewards EvIL and AIRL recovered (online/<env>-<method>/reward_maps_seed<s>.npz) beside the true
reward, on the gridworld's train, validation (where present) and test wall layouts and over the reacher's
workspace."""

import numpy as np
import streamlit as st

from app import array_files, data, plots, reward_seeds

STAGES = {0: "both goals present", 1: "goal 1 found"}

st.title("Rewards")
st.caption(
    "The reward each method recovered, beside the true reward. A recovered reward is only defined up to scale "
    "and offset, so every map is min-max scaled on its own (0 = its lowest cell, 1 = its highest; the raw value "
    "is in the tooltip): compare where a map is high, not its numbers across maps."
)

online = data.online_dir()
if not online.is_dir():
    st.info(f"`{online}` is missing. Recover the rewards with `{data.REPRO_ONLINE}`.")
    st.stop()


def choose(env: str) -> tuple[str, int]:
    """Method and seed pickers; raises MissingResult when the chosen method has no reward maps."""
    left, right = st.columns([2, 1])
    with left:
        method = st.radio(
            "Recovered reward",
            data.REWARD_METHODS,
            format_func=data.METHOD_TITLES.get,
            horizontal=True,
            key=f"rw-{env}-method",
        )
    seeds = array_files.reward_map_seeds(env, method)
    with right:
        # The method is part of the key: each method has its own list of seeds.
        seed = st.selectbox("Seed", seeds, key=f"rw-{env}-{method}-seed")
    return method, int(seed)


def all_seeds(env: str, method: str) -> None:
    """Every seed's reward beside the truth on one colour scale, and each one's similarity to the truth."""
    st.markdown(f"**All seeds of {data.METHOD_TITLES[method]}, one colour scale**")
    load = array_files.load_gridworld_rewards if env == "gridworld" else array_files.load_reacher_rewards
    maps_by_seed = {seed: load(method, seed) for seed in array_files.reward_map_seeds(env, method)}
    left, right = st.columns([2, 1])
    with left:
        scale = st.radio("Colour scale", list(reward_seeds.SCALES), format_func=reward_seeds.SCALES.get,
                         horizontal=True, key=f"rw-{env}-scale")  # fmt: skip
    first = next(iter(maps_by_seed.values()))
    title = f"{data.ENV_TITLES[env]}: {data.METHOD_TITLES[method]}, every seed beside the true reward"
    if env == "gridworld":
        layouts = tuple(d for d in array_files.reward_map_dynamics(first)
                        if all(f"{d}_walls" in m for m in maps_by_seed.values()))  # fmt: skip
        with right:
            layout = st.radio("Layout", layouts, format_func=data.dynamics_title, horizontal=True, key="rw-gw-layout")
        titles, rows = reward_seeds.gridworld_panels(maps_by_seed, layout, scale)
        (r1, c1), (r2, c2) = first["goals"].tolist()
        height, width = rows[0][0].shape
        fig = reward_seeds.seed_grid_figure(
            titles, rows, np.arange(width), np.arange(height), [[(c1, r1), (c2, r2)], [(c2, r2)]],
            f"{title} ({data.dynamics_title(layout)} layout)", ["stage 0", "stage 1"], square=True,
        )  # fmt: skip
    else:
        layouts = ()
        titles, rows = reward_seeds.reacher_panels(maps_by_seed, scale)
        fig = reward_seeds.seed_grid_figure(
            titles, rows, first["x"], first["y"], [[tuple(first["goal"])]], title, [""], square=False
        )
    st.plotly_chart(fig, width="stretch", key=f"rw-{env}-all-seeds")
    table = reward_seeds.similarity_table(env, data.METHOD_TITLES[method], maps_by_seed, layouts)
    st.dataframe(table, hide_index=True, key=f"rw-{env}-similarity")
    demo_note = (
        "Pearson r on the demonstrations' states needs both rewards at those states (`demo_learned`, `demo_true` "
        "in the reward-map file); these files do not hold them, so that column is empty."
        if not table["demo states"].any()
        else "Pearson r on demo states: over the train demonstrations' landing states the pipeline recorded."
    )
    st.caption(
        f"{reward_seeds.mean_row(table)}. Pearson r (1: the same up to a positive scale and an offset) and the "
        "EPIC distance of Gleave et al. 2021 (0: the same up to a positive scale and potential shaping; 0.71: "
        "unrelated; 1: the negated reward) of each recovered reward to the true one, over the map's states "
        "(uniform coverage; walls left out). For a reward of the next state only, EPIC is sqrt((1 - r) / 2) of "
        f"the map's Pearson r. {demo_note}"
    )


def gridworld_section() -> None:
    with data.show_problems():
        method, seed = choose("gridworld")
        maps = array_files.load_gridworld_rewards(method, seed)
        name = data.METHOD_TITLES[method]
        for stage, stage_title in STAGES.items():
            st.markdown(f"**Stage {stage}: {stage_title}**")
            panels = [(f"true reward, stage {stage}", maps[f"true_stage{stage}"], None, "true")]
            for dynamics in array_files.reward_map_dynamics(maps):
                title = f"{name}, {data.dynamics_title(dynamics)} layout, stage {stage}"
                panels.append((title, maps[f"{dynamics}_stage{stage}"], maps[f"{dynamics}_walls"], dynamics))
            for column, (title, reward, walls, tag) in zip(st.columns(len(panels)), panels, strict=True):
                with column:
                    fig = plots.reward_grid_figure(reward, walls, maps["goals"], stage, title)
                    st.plotly_chart(fig, width="stretch", key=f"rw-grid-{tag}-{stage}")
        st.caption(
            "r(s') of landing on each cell, with the goals fixed at the numbered stars (hollow: already found). "
            "Dark cells are walls. The true reward pays 1 for entering the next goal, whatever the walls. "
            "Layouts: train (the demonstrations'), validation (where every choice is made), test (reported only)."
        )
        all_seeds("gridworld", method)


def reacher_section() -> None:
    with data.show_problems():
        method, seed = choose("reacher")
        maps = array_files.load_reacher_rewards(method, seed)
        panels = (
            ("true reward", maps["true"], "true"),
            (f"{data.METHOD_TITLES[method]} seed {seed}", maps["learned"], "learned"),
        )
        for column, (title, reward, tag) in zip(st.columns(2), panels, strict=True):
            with column:
                fig = plots.reward_field_figure(maps["x"], maps["y"], reward, maps["goal"], title)
                st.plotly_chart(fig, width="stretch", key=f"rw-reacher-{tag}")
        goal = ", ".join(f"{v:.2f}" for v in maps["goal"])
        st.caption(
            f"r(s') over the fingertip positions the arm can reach, for the goal at ({goal}) (the star); "
            "blank outside the reachable disc."
        )
        all_seeds("reacher", method)


SECTIONS = {"gridworld": gridworld_section, "reacher": reacher_section}
for tab, env in zip(st.tabs([data.ENV_TITLES[e] for e in data.ONLINE_ENVS]), data.ONLINE_ENVS, strict=True):
    with tab:
        SECTIONS[env]()
