"""Overview: how EvIL, BC and AIRL (and every other method or variant in summary.json) compare per environment
and dynamics, over seeds; the references; every group in a long table; the claims (claims.json)."""

import streamlit as st

from app import bars, data, evidence, tables

VERDICT_BADGES = {
    "holds": ":green-badge[:material/check_circle: holds]",
    "does not hold": ":red-badge[:material/cancel: does not hold]",
    "not run": ":gray-badge[:material/schedule: not run]",
}
METRIC_TITLES = {
    "normalized_return": "normalized return",
    "return": "return",
    "cross_entropy": "cross-entropy",
    "env_steps": "env steps",
}
MATRIX_CAPTIONS = {
    "normalized_return": "Normalised return of a fresh agent trained on each recovered reward (BC: its policy): "
    "0 = random policy, 1 = expert; higher is better.",
    "cross_entropy": "Cross-entropy of the judged policy on the expert's demonstrations of that dynamics, in nats "
    "per action; lower is better. Discrete actions: ≥ 0 (a uniform policy scores log |A|). Continuous actions: "
    "a Gaussian negative log-likelihood (a density), which can be negative and is not comparable across "
    "environments.",
}
COMMON_CAPTION = (
    f"Mean ± standard error over seeds (n = seeds); `{tables.BEST_MARK.strip()}` marks the best mean of the row. "
    "Train dynamics: the online stage; validation and test dynamics: the transfer stage; other stages and "
    "variants get their own column."
)

st.title("Overview")
st.caption(data.DYNAMICS_NOTE)


def comparison(rows) -> None:
    cells = tables.comparison_cells(rows)
    if cells.empty:
        st.info("The chosen stages hold no EvIL, BC, AIRL or other learner rows.")
        return
    for metric, (title, _higher) in tables.COMPARED.items():
        st.subheader(title[0].upper() + title[1:], anchor=evidence.ANCHORS[metric])
        # The matrix takes the page's width (a column per method, no wrapped cells); its bar chart right below.
        st.table(tables.comparison_matrix(cells, metric), hide_index=True)
        st.caption(MATRIX_CAPTIONS[metric] + " " + COMMON_CAPTION)
        fig = bars.comparison_bars(cells, metric, f"{title}, ± standard error", title)
        st.plotly_chart(fig, width="stretch", key=f"overview-bars-{metric}")


def long_table(rows) -> None:
    table = tables.mean_se_table(rows)
    shown = table[[*data.GROUP_KEYS, "seeds"]].copy()
    shown["dynamics"] = shown["dynamics"].map(data.dynamics_title)
    if not (shown["variant"].fillna("") != "").any():
        shown = shown.drop(columns="variant")
    for metric, title in METRIC_TITLES.items():
        means, ses = table[f"{metric}_mean"], table[f"{metric}_se"]
        shown[title] = [tables.format_mean_se(m, s) for m, s in zip(means, ses, strict=True)]
    # BC never touches the environment: "0 ± 0" env steps would read like a measurement.
    shown.loc[(table["env_steps_mean"] == 0) & (table["env_steps_se"].fillna(0) == 0), "env steps"] = "none"
    st.dataframe(shown, hide_index=True, width="stretch")


with data.show_problems():
    rows, recovery = data.load_summary()
    if rows.empty:
        st.info(f"`{data.results_dir() / 'summary.json'}` has no rows yet. Fill it with `{data.REPRO_ALL}`.")
    else:
        stages = data.sorted_names(rows["stage"], data.STAGES)
        chosen = st.multiselect("Stages", stages, default=stages, key="overview-stages")
        shown_rows = rows[rows["stage"].isin(chosen)]
        seeds = sorted(int(s) for s in shown_rows["seed"].unique())
        st.caption(
            f"Shown: {len(shown_rows)} of {len(rows)} runs ({len(chosen)} of {len(stages)} stages), "
            f"{len(seeds)} seeds ({', '.join(map(str, seeds)) or 'none'}), "
            f"{shown_rows['wall_s'].sum() / 3600:.2f} h of wall-clock time."
        )
        comparison(shown_rows)
        st.subheader("References")
        references = tables.references_table(shown_rows)
        if references.empty:
            st.caption("No expert or random rows in the chosen stages.")
        else:
            st.table(references, hide_index=True)
            st.caption("The experts stage's PPO expert and uniform random policy on each dynamics (mean ± se, n).")
        shown_recovery = recovery[recovery["stage"].isin(chosen)] if not recovery.empty else recovery
        if not shown_recovery.empty:
            st.subheader("Recovered environment parameters")
            st.dataframe(shown_recovery, hide_index=True, width="stretch")
        with st.expander("Every stage / env / method / variant / dynamics (long table)"):
            long_table(shown_rows)

st.header("Claims")
with data.show_problems():
    claims = data.load_claims()
    if not claims:
        path = data.results_dir() / "claims.json"
        st.info(f"`{path}` lists no claims yet. Fill it with `{data.REPRO_ALL}`.")
    else:
        verdicts = [c["verdict"] for c in claims]
        st.caption(" · ".join(f"{verdicts.count(v)} {v}" for v in data.VERDICTS))
        present = [v for v in data.VERDICTS if v in verdicts]
        wanted = st.multiselect("Verdicts", present, default=present, key="overview-verdicts")
        claims = [c for c in claims if c["verdict"] in wanted]
    for claim in claims:
        with st.container(border=True):
            st.markdown(f"{VERDICT_BADGES[claim['verdict']]} **{claim['id']}** — {claim['text']}")
            if claim["evidence"]:
                st.caption(claim["evidence"])
            chart = evidence.claim_chart(claim)
            if chart is not None:
                st.markdown(f":material/insert_chart: Evidence chart: [{chart[1]}]({chart[0]})")
