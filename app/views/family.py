"""Transfer over families (issue 19): how EvIL, BC and AIRL, and the true-reward judge (the ceiling), generalise over
a seeded family of dynamics per env: the spread over members, the return against the dynamics parameter, the
gridworld's worst members drawn beside the judge's path, and the family claims."""

import pandas as pd
import streamlit as st

from app import data
from app import family_files as ff
from app import family_plots as fp

VERDICT_BADGES = {
    "holds": ":green-badge[:material/check_circle: holds]",
    "does not hold": ":red-badge[:material/cancel: does not hold]",
    "not run": ":gray-badge[:material/schedule: not run]",
}
FAMILY_LABELS = {"test": "test (reported only)", "val": "validation (where choices are made)"}

st.title("Transfer over families")
st.caption(
    "What each method recovered from the train-dynamics demos, judged in every member of a seeded family of "
    "dynamics: EvIL's and AIRL's rewards train fresh PPO agents in each member (the transfer judge), BC's policy is "
    "evaluated there as it is. Normalised return per member: 0 = a uniform random policy in that member, 1 = the "
    "member's reference (the oracle in gridworld, the true-reward judge elsewhere: members.json). The true-reward "
    "judge is a fresh PPO agent trained on the member's own reward: the ceiling. Choices are made on the "
    "validation family; the test family is only reported."
)


def reference_title(members: dict | None) -> str:
    return "reference" if members is None else fp.REFERENCE_TITLES[members["reference"]]


def distribution(env: str, family: str, means: pd.DataFrame, param: str, reference: str) -> None:
    st.subheader("Spread over members")
    left, right = st.columns([3, 2])
    heading = f"{data.ENV_TITLES.get(env, env)}: normalised return per member, {data.dynamics_title(family)} family"
    with left:
        st.plotly_chart(fp.box_figure(means, param, reference, heading), width="stretch", key=f"fam-{env}-box")
    with right:
        st.dataframe(fp.spread_table(means).round(3), hide_index=True, key=f"fam-{env}-spread")
        st.caption("Over members, each the mean over seeds (what the box draws): median, quartiles Q1 and Q3, IQR.")


def curve(env: str, family: str, means: pd.DataFrame, param: str, reference: str) -> None:
    st.subheader(f"Against {param}")
    heading = f"{data.ENV_TITLES.get(env, env)}: normalised return against {param}, {data.dynamics_title(family)}"
    heading += " family"
    st.plotly_chart(fp.curve_figure(means, param, reference, heading), width="stretch", key=f"fam-{env}-curve")
    log = " (log axis)" if param in fp.LOG_PARAMS else ""
    st.caption(
        f"Line: the mean over seeds per member, members in order of {param}{log}; band: min to max over seeds "
        f"(none for the judge's single seed). Dotted: 0 = random, 1 = {reference}."
    )


def judge_paths(members: dict, family: str) -> dict | None:
    """The true-reward judge's episodes (seed 0), or None after saying why they cannot be drawn."""
    with data.show_problems():
        return ff.load_paths(ff.JUDGE, members, family, 0)
    return None


def worst_section(family: str, rows: pd.DataFrame, means: pd.DataFrame, members: dict) -> None:
    learners = [m for m in fp.LEARNERS if m in set(means["method"])]
    if not learners:
        st.caption("No EvIL, BC or AIRL rows in this family.")
        return
    left, right = st.columns(2)
    with left:
        method = st.selectbox("Method", learners, format_func=fp.title, key="fam-worst-method")
    seeds = sorted(int(s) for s in rows.loc[rows["method"] == method, "seed"].unique())
    with right:
        seed = st.selectbox("Seed (its path)", seeds, key="fam-worst-seed")
    worst = fp.worst_members(means, method)
    listed = members["members"][members["members"]["family"] == family].set_index("member")
    judge = judge_paths(members, family)
    agent = None
    with data.show_problems():
        agent = ff.load_paths(method, members, family, seed)
    per_seed = rows.set_index(["method", "member", "seed"])["normalized_return"]
    for member, mean, value in zip(worst["member"], worst["mean"], worst["value"], strict=True):
        if member not in listed.index:
            st.warning(f"Member {member} of summary.json is not in `{ff.members_file('gridworld')}`.")
            continue
        position, walls = int(listed.loc[member, "position"]), members["walls"][(family, member)]
        where = f"member {member} ({members['param']} {value:.3g})"
        panels = []
        if agent is not None:
            score = per_seed.get((method, member, seed), float("nan"))
            heading = f"{where}: {fp.title(method)} seed {seed}, {score:.2f} (mean {mean:.2f})"
            panels.append((heading, agent, "agent"))
        if judge is not None:
            score = per_seed.get((ff.JUDGE, member, 0), float("nan"))
            panels.append((f"{where}: true-reward judge seed 0, {score:.2f}", judge, "judge"))
        for column, (heading, paths, tag) in zip(st.columns(2), panels, strict=False):
            with column:
                fig = fp.layout_figure(walls, paths["agent"][position], paths["goals"][position], heading)
                st.plotly_chart(fig, width="stretch", key=f"fam-worst-{member}-{tag}")
    st.caption(
        f"The {fp.WORST} {data.dynamics_title(family)} members where {fp.title(method)}'s mean normalised return "
        "over seeds is lowest (titles: that seed's normalised return, then the mean). Dark cells: walls; stars: "
        "goal 1 and goal 2 (visited in order); the path runs dark to light. Right: the true-reward judge in the "
        "same member: if it also fails, the layout is hard; if it succeeds, what the method learned is wrong there."
    )


def env_section(env: str, rows: pd.DataFrame) -> None:
    members = None
    with data.show_problems():
        members = ff.load_members(env)
    present = [f for f in ("test", "val") if f in set(rows["family"])]
    family = st.radio("Family", present, format_func=FAMILY_LABELS.get, horizontal=True, key=f"fam-{env}-family")
    shown = rows[rows["family"] == family]
    unscored = shown["normalized_return"].isna()
    if unscored.any():
        st.warning(f"{int(unscored.sum())} rows of summary.json have no normalised return (left out).")
        shown = shown[~unscored]
    if shown.empty:
        return
    repeated = shown.duplicated(["method", "member", "seed"])
    if repeated.any():
        method, member, seed = shown.loc[repeated, ["method", "member", "seed"]].iloc[0]
        st.error(
            f"Cannot read `{data.results_dir() / 'summary.json'}`: its {env} {family} family rows hold {method} member "
            f"{member} seed {seed} more than once."
        )
        return
    param = str(shown["param"].iloc[0])
    means = fp.member_means(shown)
    reference = reference_title(members)
    seeds = shown.groupby("method", sort=False)["seed"].nunique()
    st.caption(
        f"{shown['member'].nunique()} members, {param} from {shown['value'].min():.3g} to {shown['value'].max():.3g}; "
        + ", ".join(f"{fp.title(m)} {n} seed{'s' if n != 1 else ''}" for m, n in seeds.items())
        + "."
    )
    distribution(env, family, means, param, reference)
    curve(env, family, means, param, reference)
    if env == "gridworld" and members is not None:
        st.subheader("Worst members")
        with data.show_problems():
            worst_section(family, shown, means, members)


def claims_section() -> None:
    st.header("Claims")
    with data.show_problems():
        claims = [c for c in data.load_claims() if str(c["id"]).startswith("family-")]
        if not claims:
            st.caption(f"`{data.results_dir() / 'claims.json'}` holds no family claims yet (`{ff.REPRO_ROWS}`).")
        for claim in claims:
            with st.container(border=True):
                st.markdown(f"{VERDICT_BADGES[claim['verdict']]} **{claim['id']}** — {claim['text']}")
                if claim["evidence"]:
                    st.caption(claim["evidence"])


rows = None
with data.show_problems():
    rows = data.load_family()
    if rows.empty:
        # Not an info box: the rest of summary.json is there, these stages were not run (or predate it).
        st.warning(
            f"`{data.results_dir() / 'summary.json'}` holds no dynamics-family rows (results from before the family "
            f"stages, or they were not run). Produce them with `{ff.REPRO_ROWS}`.",
            icon=":material/hourglass_empty:",
        )
if rows is not None and not rows.empty:
    envs = data.sorted_names(rows["env"], data.ENVS)
    for tab, env in zip(st.tabs([data.ENV_TITLES.get(e, e) for e in envs]), envs, strict=True):
        with tab:
            env_section(env, rows[rows["env"] == env])
claims_section()
