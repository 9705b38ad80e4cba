"""Overview: each stage/env/method/variant/dynamics over seeds (summary.json) and the claims (claims.json)."""

import streamlit as st

from app import data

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

st.title("Overview")
st.caption("Mean ± standard error over seeds. Normalized return: 0 = random policy, 1 = expert. " + data.DYNAMICS_NOTE)

with data.show_problems():
    rows, _recovery = data.load_summary()
    if rows.empty:
        st.info(f"`{data.results_dir() / 'summary.json'}` has no rows yet. Fill it with `{data.REPRO_ALL}`.")
    else:
        stages = data.sorted_names(rows["stage"], data.STAGES)
        chosen = st.multiselect("Stages", stages, default=stages)
        table = data.mean_se_table(rows[rows["stage"].isin(chosen)])
        shown = table[[*data.GROUP_KEYS, "seeds"]].copy()
        shown["dynamics"] = shown["dynamics"].map(data.dynamics_title)
        for metric, title in METRIC_TITLES.items():
            shown[title] = [
                data.format_mean_se(m, s) for m, s in zip(table[f"{metric}_mean"], table[f"{metric}_se"], strict=True)
            ]
        st.dataframe(shown, hide_index=True, width="stretch")
        st.caption(
            f"{len(rows)} runs, {rows['seed'].nunique()} seeds, "
            f"{rows['wall_s'].sum() / 3600:.2f} h of wall-clock time in total."
        )

st.header("Claims")
with data.show_problems():
    claims = data.load_claims()
    if not claims:
        path = data.results_dir() / "claims.json"
        st.info(f"`{path}` lists no claims yet. Fill it with `{data.REPRO_ALL}`.")
    else:
        verdicts = [c["verdict"] for c in claims]
        st.caption(" · ".join(f"{verdicts.count(v)} {v}" for v in data.VERDICTS))
    for claim in claims:
        with st.container(border=True):
            st.markdown(f"{VERDICT_BADGES[claim['verdict']]} **{claim['id']}** — {claim['text']}")
            if claim["evidence"]:
                st.caption(claim["evidence"])
