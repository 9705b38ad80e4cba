"""Which commit, ``params.yaml`` and date the results came from (``provenance.json``, written by the report stage),
and whether they look stale: shown in the sidebar of every page.

``provenance.json`` (``dvc repro report``): ``{"commit": sha | null, "dirty": bool | null, "params_digest": sha256
hex | null, "dvc_lock_digest": sha256 hex | null, "date": ISO time, "host": {"machine", "cpu", "isa", "jax",
"jaxlib", "xla_flags"} (optional: older results lack it)}``; the sidebar says which machine computed them. The
staleness check compares the digests recorded there with those of the ``params.yaml`` and ``dvc.lock`` beside the
results folder (its parent is taken to be the project); a cheap stand-in for ``dvc status``, which would need DVC and
the repository. The ``dvc.lock`` digest is ``evil.contract.lock_digest``, the one ``pipeline/report.py`` records.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import streamlit as st

from app import data
from evil.contract import lock_digest  # the digest the report stage records (one implementation)

FILE = "provenance.json"
REPRO_REPORT = "dvc repro report"
MISSING = "no provenance recorded (results made before the report stage wrote it)"


def file_digest(text: bytes) -> str:
    return hashlib.sha256(text).hexdigest()


@data._parser
def _parse_provenance(file: Path) -> dict:
    doc = data._read_json(file)
    if not isinstance(doc, dict):
        raise data.MalformedResult(file, f"expected a JSON object, found {type(doc).__name__}")
    none = type(None)
    kinds_of = {"commit": (str, none), "dirty": (bool, none), "params_digest": (str, none),
                "dvc_lock_digest": (str, none), "date": (str,)}  # fmt: skip
    for key, kinds in kinds_of.items():
        if key not in doc or not isinstance(doc[key], kinds):
            raise data.MalformedResult(file, f"{key!r} is missing or of the wrong type ({doc.get(key)!r})")
    host = doc.get("host")  # absent in results made before the report recorded it
    if host is not None and not (isinstance(host, dict) and all(isinstance(v, (str, none)) for v in host.values())):
        raise data.MalformedResult(file, f"'host' is not a mapping of names to strings ({host!r})")
    return doc


def host_caption(host: dict | None) -> str:
    """Where the numbers were computed: XLA compiles for the host CPU, so another CPU gives other numbers."""
    if not host:
        return "Computed on an unrecorded machine (results made before the report recorded it)."
    isa = f", {host['isa']}" if host.get("isa") else ""
    return (
        f"Computed on {host.get('cpu') or 'an unnamed CPU'} ({host.get('machine') or '?'}{isa}), jax "
        f"{host.get('jax') or '?'}: XLA compiles for the CPU it runs on, so another CPU reproduces other numbers."
    )


@data._parser
def _parse_digest(file: Path, kind: str) -> str:
    """The digest the report stage records of ``file``: ``kind`` "params" (params.yaml) or "lock" (dvc.lock)."""
    digest = file_digest if kind == "params" else lock_digest
    try:
        return digest(file.read_bytes())
    except OSError as exc:
        raise data.MalformedResult(file, f"cannot be read ({exc})") from None


def load_provenance(root: Path | None = None) -> dict:
    return data._read(_parse_provenance, (root or data.results_dir()) / FILE, REPRO_REPORT)


def project_of(root: Path) -> Path | None:
    """The project the results folder belongs to: its parent, where that holds a params.yaml; else None."""
    parent = root.resolve().parent
    return parent if (parent / "params.yaml").is_file() else None


def _current(parse, path: Path, *args) -> str | None:
    try:
        return data._read(parse, path, REPRO_REPORT, *args)
    except data.MissingResult:
        return None


def short(digest: str | None) -> str:
    return "none" if digest is None else digest[:12]


def stale_warnings(provenance: dict, project: Path) -> list[str]:
    """One message per input that changed since the report stage recorded it."""
    warnings = []
    params = _current(_parse_digest, project / "params.yaml", "params")
    if params != provenance["params_digest"]:
        warnings.append(
            f"`params.yaml` changed since these results were made (digest {short(provenance['params_digest'])} "
            f"then, {short(params)} now); run `dvc repro`. A digest comparison: a cheap stand-in for `dvc status`."
        )
    lock = _current(_parse_digest, project / "dvc.lock", "lock")
    if lock != provenance["dvc_lock_digest"]:
        warnings.append(
            f"`dvc.lock` changed since these results were made (digest {short(provenance['dvc_lock_digest'])} "
            f"then, {short(lock)} now): a stage ran or was recorded after the report; run `dvc repro` (if the "
            "report is up to date, `dvc repro --force --single-item report` re-records it). "
            "A digest comparison: a cheap stand-in for `dvc status`."
        )
    return warnings


def sidebar(root: Path | None = None) -> None:
    """The results' provenance in the sidebar, and a warning per input changed since."""
    root = root or data.results_dir()
    try:
        provenance = load_provenance(root)
    except data.MissingResult:
        st.sidebar.caption(f"Provenance: {MISSING}; `{REPRO_REPORT}` records it.")
        return
    except data.ResultsProblem as exc:
        st.sidebar.error(exc.message, icon=":material/error:")
        return
    commit = provenance["commit"]
    state = {True: " (with uncommitted changes)", False: "", None: ""}[provenance["dirty"]]
    st.sidebar.caption(
        f"Made from commit `{commit[:10] if commit else 'unknown (no git)'}`{state}, "
        f"`params.yaml` digest `{short(provenance['params_digest'])}`, on {provenance['date']}."
    )
    st.sidebar.caption(host_caption(provenance.get("host")))
    project = project_of(root)
    if project is None:
        st.sidebar.caption(
            f"`{root}` is not inside a project (no `params.yaml` beside it): nothing to compare these results with, "
            "so staleness is not checked."
        )
        return
    for message in stale_warnings(provenance, project):
        st.sidebar.warning(message, icon=":material/update:")
