"""Which chart shows a claim's evidence, read from the claim's id (``<stage>-<env>-[<dynamics>-]<what>``, as
``pipeline/claims.py`` names them); a claim may also name it outright with an optional ``"chart"`` key."""

from __future__ import annotations

from app.data import DYNAMICS, ENV_TITLES, ENVS, dynamics_title

# Anchors of the Overview's comparison sections (st.subheader(..., anchor=...)).
ANCHORS = {"normalized_return": "normalised-return", "cross_entropy": "cross-entropy"}
PAGE_TITLES = {"overview": "Overview", "experts": "Experts & demos", "curves": "Training curves"}


def claim_chart(claim: dict) -> tuple[str, str] | None:
    """(markdown link target, description) of the chart with a claim's evidence, or None when nothing fits.

    Targets: ``#normalised-return`` / ``#cross-entropy`` on the Overview, ``experts`` or ``curves`` (page URLs)."""
    named = claim.get("chart")
    if isinstance(named, str) and named:
        return named, f"the chart `{named}` the claim names"
    tokens = str(claim.get("id", "")).lower().replace("_", "-").split("-")
    env = next((t for t in tokens if t in ENVS), None)
    dynamics = next((t for t in tokens if t in DYNAMICS), None)
    where = ", ".join(x for x in (ENV_TITLES.get(env, ""), dynamics and f"{dynamics_title(dynamics)} dynamics") if x)
    suffix = f" ({where})" if where else ""
    if tokens[0] == "experts" and env:
        return "experts", f"{PAGE_TITLES['experts']} › {ENV_TITLES[env]}: demonstrations and expert curves"
    if any(t in ("fitness", "signal", "bound", "diagnostics") for t in tokens) and env:
        return "curves", f"{PAGE_TITLES['curves']} › {ENV_TITLES[env]} › EvIL diagnostics"
    if "return" in tokens and env:
        return f"#{ANCHORS['normalized_return']}", f"Overview › normalised return{suffix}"
    if any(t in ("ce", "cross", "entropy") for t in tokens) and env:
        return f"#{ANCHORS['cross_entropy']}", f"Overview › cross-entropy{suffix}"
    if env:
        return "curves", f"{PAGE_TITLES['curves']} › {ENV_TITLES[env]}"
    return None
