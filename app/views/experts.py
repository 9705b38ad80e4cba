"""Experts & demos: expert metrics, PPO expert training curves and the demonstrations, per environment."""

import pandas as pd
import streamlit as st

from app import array_files, curve_files, data, plots

st.title("Experts & demos")
st.caption("The PPO experts trained on the true reward, and the demonstrations EvIL learns from. " + data.DYNAMICS_NOTE)

root = data.experts_dir()
if not root.is_dir():
    st.info(f"`{root}` is missing. Train the experts with `{data.REPRO_EXPERTS}`.")
    st.stop()

st.header("Expert metrics")
tables = []
for env in data.ENVS:
    with data.show_problems():
        tables.append(data.load_expert_metrics(env))
if tables:
    metrics = pd.concat(tables, ignore_index=True)
    metrics["dynamics"] = metrics["dynamics"].map(data.dynamics_title)
    st.dataframe(metrics, hide_index=True, width="stretch")


def curves_section(env: str) -> None:
    curves = {}
    # Validation is drawn where its curve exists (results from before it existed have none).
    for dynamics in curve_files.expert_curve_dynamics(env):
        with data.show_problems():
            curves[dynamics] = curve_files.load_expert_curve(env, dynamics)
    if curves:
        title = f"{data.ENV_TITLES[env]}: PPO expert training curve"
        fig = plots.curves_figure(curves, title, data.DYNAMICS_TITLES)
        st.plotly_chart(fig, width="stretch", key=f"curve-{env}")
        gaps = sum(int(frame["true_return"].isna().sum()) for frame in curves.values())
        if gaps:
            st.caption(f"{gaps} updates in which no episode finished (no return to report) are bridged.")


def episode_picker(label: str, episodes: int, key: str) -> int:
    # The episode count is part of the key: a rerun of the pipeline with fewer demos gets a fresh widget
    # instead of a stored index above the new maximum.
    return int(st.number_input(label, min_value=0, max_value=episodes - 1, value=0, step=1, key=f"{key}-of-{episodes}"))


def gridworld_episode(demo: dict, i: int, title: str):
    return plots.gridworld_figure(demo["walls"], demo["agent"][i], demo["goals"][i], title)


def pointmass_episode(demo: dict, i: int, title: str):
    return plots.pointmass_figure(demo["xy"], demo["goal"], demo["obstacle"], i, title)


# env -> (loader, the array whose first axis counts episodes, widget key prefix, what differs between the
# dynamics, figure of one episode)
DEMOS = {
    "gridworld": (array_files.load_gridworld_demos, "agent", "grid", "layout", gridworld_episode),
    "pointmass": (array_files.load_pointmass_demos, "xy", "pm", "dynamics", pointmass_episode),
}


def demos_section(env: str) -> None:
    load, episodes, prefix, differs, figure = DEMOS[env]
    with data.show_problems():
        demos = load()  # train, validation (where the file has it), test, in that order
        for column, (dynamics, demo) in zip(st.columns(len(demos)), demos.items(), strict=True):
            name = data.dynamics_title(dynamics)
            with column:
                n = len(demo[episodes])
                i = episode_picker(f"{name} trajectory (of {n})", n, f"{prefix}-{dynamics}")
                fig = figure(demo, i, f"{name} {differs}, trajectory {i}")
                st.plotly_chart(fig, width="stretch", key=f"{prefix}-fig-{dynamics}")
                st.caption(f"{name.capitalize()}: {data.DYNAMICS_ROLES.get(dynamics, '')}.")


st.header("Per environment")
for tab, env in zip(st.tabs([data.ENV_TITLES[env] for env in data.ENVS]), data.ENVS, strict=True):
    with tab:
        if env in DEMOS:
            st.subheader("Demonstrations")
            demos_section(env)
        st.subheader("Expert training")
        curves_section(env)
