"""Ablations (issue 16): EvIL's parts switched off or swapped one at a time on Gridworld, every setting beside the
reference setting (final metrics ± se over seeds, fitness curves beside the true and the null reward's), the
ES-gradient cosine against the inner-loop length beside chance, the shaping panel (learning curves with and
without the evolved potential Φ), and the ablation and shaping claims."""

import streamlit as st

from app import ablate_files as af
from app import ablate_plots as ap
from app import data

VERDICT_BADGES = {
    "holds": ":green-badge[:material/check_circle: holds]",
    "does not hold": ":red-badge[:material/cancel: does not hold]",
    "not run": ":gray-badge[:material/schedule: not run]",
}
CLAIM_PREFIXES = ("ablate-", "shaping-")

st.title("Ablations")
st.caption(
    "Each setting is EvIL on Gridworld with one part changed (the regulariser, the inner-loop schedule, the warm "
    "start), its reward judged by fresh PPO agents on the train, validation and test dynamics. The reference "
    f"setting ({ap.REFERENCE_MARK.strip()}) stands beside every other setting. Normalised return: expert 1, "
    "random 0; cross-entropy on held-out expert demonstrations, lower is better; mean ± standard error over seeds."
)


def load_settings() -> dict[str, dict]:
    """Every setting whose metrics.json reads; a missing or damaged one says so and is left out."""
    loaded = {}
    for setting in af.settings():
        with data.show_problems():
            loaded[setting] = af.load_metrics(setting)
    return loaded


def final_section(metrics: dict[str, dict], reference: str | None) -> None:
    st.header("Final metrics per setting")
    if reference is None:
        st.warning(
            f"No reference setting read (`{af.ablate_dir() / af.REFERENCE / 'metrics.json'}`): every other setting "
            f"is shown without it. Produce it with `{af.ablate_command(af.REFERENCE)}`.",
            icon=":material/warning:",
        )
    seen = {m["group"] for m in metrics.values()} - {af.REFERENCE}
    groups = [g for g in af.GROUPS if g in seen] + sorted(seen - set(af.GROUPS))
    if not groups:
        st.caption("Only the reference setting has been run: no other setting to stand beside it.")
    for group in groups:
        title = af.GROUP_TITLES.get(group, group)
        st.subheader(title)
        settings = ap.group_settings(metrics, group, reference)
        table = ap.final_table(metrics, group, settings, reference)
        st.dataframe(table, hide_index=True, key=f"abl-table-{group}")
        stats = ap.final_stats(metrics, settings)
        left, right = st.columns(2)
        with left:
            fig = ap.final_figure(stats, "normalized_return", f"{title}: final normalised return (± se)", reference)
            st.plotly_chart(fig, width="stretch", key=f"abl-return-{group}")
        with right:
            fig = ap.final_figure(stats, "cross_entropy", f"{title}: final cross-entropy (± se)", reference)
            st.plotly_chart(fig, width="stretch", key=f"abl-ce-{group}")
    over = [s for s, m in metrics.items() if m["over_budget"]]
    st.caption(
        f"{ap.REFERENCE_MARK.strip()} and hatched bars: the reference; the dotted line is its test mean. Budget "
        "`equal`: the setting gets the reference's PPO updates and as many generations as fit; PPO updates count "
        "the members' training (the diagnostic agents measure, they do not train)."
        + (f" ⚠ Over budget (even one generation exceeds the reference's updates): {', '.join(over)}." if over else "")
    )


def curve_order(settings: list[str], metrics: dict[str, dict], reference: str | None) -> list[str]:
    """The reference first, then by group (``af.GROUPS`` order; unread settings last) and name."""
    rank = {g: i for i, g in enumerate(af.GROUPS)}
    group = lambda s: rank.get(metrics[s]["group"], len(rank)) if s in metrics else len(rank) + 1  # noqa: E731
    return sorted(settings, key=lambda s: (s != reference, group(s), s))


def curves_section(settings: list[str], reference: str | None) -> None:
    st.header("Fitness over training")
    default = settings[:2]  # the reference and the first other setting
    chosen = st.multiselect("Settings", settings, default=default, format_func=ap.label, key="abl-curve-settings")
    curves = {}
    for setting in chosen:
        with data.show_problems():
            curves[setting] = af.load_curves(setting)
    if not curves:
        st.caption("Choose one or more settings.")
        return
    palette = ap.colours(settings)
    st.plotly_chart(ap.fitness_figure(curves, palette, reference), width="stretch", key="abl-fitness")
    st.caption(
        "Solid: the ES mean's agent's fitness (cross-entropy on the training demos; band ± se over seeds). Dashed: "
        "the true reward's agent at the same inner-loop length k (the bound). Dotted: the null reward R = 0's agent. "
        "Where the bound is not clearly below the null, the fitness cannot lead the search to the true reward."
    )
    left, right = st.columns(2)
    with left:
        st.plotly_chart(ap.spread_figure(curves, palette, reference), width="stretch", key="abl-spread")
    with right:
        st.plotly_chart(ap.margin_figure(curves, palette, reference), width="stretch", key="abl-margin")
    st.caption(
        "Left: the standard deviation of the members' fitness within a generation. Right: the null reward's fitness "
        "minus the ES mean's (solid) beside minus the true reward's (dashed: what the true reward reaches)."
    )


def signal_section() -> None:
    st.header("ES-gradient signal")
    if not af.signal_dir().is_dir():
        st.info(
            f"The ES-gradient signal has not been measured yet. Measure it with `{af.signal_command()}`.",
            icon=":material/hourglass_empty:",
        )
        return
    with data.show_problems():
        signal = af.load_signal()
        pairs = None
        with data.show_problems():
            pairs = af.load_pairs()
        st.plotly_chart(ap.signal_figure(signal, pairs), width="stretch", key="abl-signal")
        sigma = "" if signal["sigma"] is None else f", σ = {signal['sigma']:g}"
        st.caption(
            f"At EvIL's initial ES mean (key {signal['init_key']}{sigma}), two independent Open-ES gradient estimates "
            "per pair, members trained k PPO updates from π₀: the cosine between them, mean ± se over pairs (points: "
            f"each pair). Grey band: chance, two estimates without signal in {signal['dim']:,} dimensions have "
            f"cosine 0 ± {signal['chance_cosine_sd']:.3g} (1/√dim). A cosine inside the band: the gradient is noise."
        )
        st.dataframe(ap.signal_table(signal), hide_index=True, key="abl-signal-table")


def shaping_target(target: str) -> None:
    shaping = None
    with data.show_problems():
        shaping = af.load_shaping(target)
    with data.show_problems():
        curves = af.load_shaping_curves(target)
        threshold = shaping["threshold"] if shaping else 0.9
        dynamics = [d for d in ("train", "val", "test") if d in set(curves["dynamics"])]
        for column, dyn in zip(st.columns(len(dynamics)), dynamics, strict=True):
            with column:
                title = f"{target}: {data.dynamics_title(dyn)} dynamics, with and without Φ"
                fig = ap.shaping_figure(curves[curves["dynamics"] == dyn], threshold, title)
                st.plotly_chart(fig, width="stretch", key=f"abl-shaping-{target}-{dyn}")
        st.caption(
            "Fresh PPO agents on the recovered reward r (grey, Φ = 0) and on r + γΦ(s') − Φ(s) with the evolved "
            "potential (blue), the same agent keys for both: normalised TRUE return (the search never sees it). "
            "Bold: the mean over seeds; faint: each seed (itself the mean over the judge's agents)."
        )
    if shaping is None:
        return
    st.dataframe(ap.steps_table(shaping["steps"], shaping["threshold"]), hide_index=True, key=f"abl-steps-{target}")
    st.caption(
        f"Env steps (per agent) until the mean curve first reaches {shaping['threshold']:g}; never: not within the "
        f"curve ({shaping['num_updates']} PPO updates). Ratio below 1: the shaped reward is learned faster. Φ "
        f"evolved for {shaping['generations']} generations, population {shaping['population']}, fitness measure "
        f"{shaping['measure']!s}."
    )
    if not shaping["search"].empty:
        with st.expander("The Φ search"):
            fig = ap.search_figure(shaping["search"], f"{target}: the Φ search per generation")
            st.plotly_chart(fig, width="stretch", key=f"abl-search-{target}")


def shaping_section() -> None:
    st.header("Shaping")
    targets = af.shaping_targets()
    if not targets:
        st.info(
            f"Shaping: not run yet (no `shaping/` results in `{data.results_dir()}`). Make it with "
            f"`{af.REPRO_SHAPING}`.",
            icon=":material/hourglass_empty:",
        )
        return
    for tab, target in zip(st.tabs(targets), targets, strict=True):
        with tab:
            shaping_target(target)


def claims_section() -> None:
    st.header("Claims")
    with data.show_problems():
        claims = [c for c in data.load_claims() if str(c["id"]).startswith(CLAIM_PREFIXES)]
        if not claims:
            st.caption(
                f"`{data.results_dir() / 'claims.json'}` holds no ablation or shaping claims yet (`{af.REPRO_CLAIMS}`)."
            )
        for claim in claims:
            with st.container(border=True):
                st.markdown(f"{VERDICT_BADGES[claim['verdict']]} **{claim['id']}** — {claim['text']}")
                if claim["evidence"]:
                    st.caption(claim["evidence"])


settings = af.settings()
if not settings:
    st.info(
        f"Ablations: not run yet (no `ablate/` results in `{data.results_dir()}`). Make them with `{af.REPRO_ABLATE}`.",
        icon=":material/hourglass_empty:",
    )
else:
    metrics = load_settings()
    reference = next((s for s, m in metrics.items() if m["group"] == af.REFERENCE), None)
    if reference is None and af.REFERENCE in metrics:
        reference = af.REFERENCE
    if metrics:
        final_section(metrics, reference)
    # The curves read on their own: the reference's folder is the reference even when its metrics.json does not read.
    curve_reference = reference or (af.REFERENCE if af.REFERENCE in settings else None)
    curves_section(curve_order(settings, metrics, curve_reference), curve_reference)
signal_section()
shaping_section()
claims_section()
