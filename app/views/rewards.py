"""Rewards: the rewards EvIL and AIRL recovered (online/<env>-<method>/reward_maps_seed<s>.npz) beside the true
reward, on the gridworld's train, validation (where present) and test wall layouts and over the reacher's
workspace."""

import streamlit as st

from app import data, plots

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
    seeds = data.reward_map_seeds(env, method)
    with right:
        # The method is part of the key: each method has its own list of seeds.
        seed = st.selectbox("Seed", seeds, key=f"rw-{env}-{method}-seed")
    return method, int(seed)


def gridworld_section() -> None:
    with data.show_problems():
        method, seed = choose("gridworld")
        maps = data.load_gridworld_rewards(method, seed)
        name = data.METHOD_TITLES[method]
        for stage, stage_title in STAGES.items():
            st.markdown(f"**Stage {stage}: {stage_title}**")
            panels = [(f"true reward, stage {stage}", maps[f"true_stage{stage}"], None, "true")]
            for dynamics in data.reward_map_dynamics(maps):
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


def reacher_section() -> None:
    with data.show_problems():
        method, seed = choose("reacher")
        maps = data.load_reacher_rewards(method, seed)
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


SECTIONS = {"gridworld": gridworld_section, "reacher": reacher_section}
for tab, env in zip(st.tabs([data.ENV_TITLES[e] for e in data.ONLINE_ENVS]), data.ONLINE_ENVS, strict=True):
    with tab:
        SECTIONS[env]()
