"""EvIL dashboard, run with ``streamlit run app/main.py``: reads ``$EVIL_RESULTS`` (default ``results/``).

It never trains and never imports JAX.

To add a page: write ``app/views/<name>.py`` (load inputs through ``app.data`` inside
``data.show_problems()``, draw with ``app.plots``) and append an ``st.Page`` for it to ``PAGES`` below; the
app tests visit every file in ``app/views/`` on complete and on empty results.

The page folder must not be called ``pages/``: Streamlit 1.68 still treats a ``pages/`` folder beside the
entry script as a v1 multipage app, and a first visit to a deep link (``/experts``) on a fresh server then
runs that page file alone, without this script, its set-up or ``st.navigation``.
"""

import sys
from pathlib import Path

# `streamlit run` puts only app/ on sys.path; the pages import the `app` package from the repository root.
_REPO_ROOT = str(Path(__file__).resolve().parent.parent)
if _REPO_ROOT not in sys.path:
    sys.path.insert(0, _REPO_ROOT)

import streamlit as st  # noqa: E402

from app import data, provenance  # noqa: E402

PAGES = [
    st.Page("views/overview.py", title="Overview", icon=":material/table_chart:", default=True),
    st.Page("views/experts.py", title="Experts & demos", icon=":material/school:"),
    st.Page("views/curves.py", title="Training curves", icon=":material/show_chart:"),
    st.Page("views/rewards.py", title="Rewards", icon=":material/grid_on:"),
    st.Page("views/recovery.py", title="Environment recovery", icon=":material/travel_explore:"),
    st.Page("views/family.py", title="Transfer over families", icon=":material/stacks:"),
    st.Page("views/offline.py", title="Offline variants", icon=":material/cloud_off:"),
    st.Page("views/ablations.py", title="Ablations", icon=":material/science:"),
    st.Page("views/sweeps.py", title="Sweeps", icon=":material/tune:"),
]

# A local file: an emoji or a :material/...: page icon makes the browser fetch its favicon from a CDN.
ICON = Path(__file__).resolve().parent / "icon.png"

st.set_page_config(page_title="EvIL dashboard", page_icon=str(ICON), layout="wide")
page = st.navigation(PAGES)
st.sidebar.caption(f"Results: `{data.results_dir()}`  \nSet `{data.RESULTS_ENV_VAR}` to read another folder.")
problem = data.folder_problem()
if problem is not None:
    # One message for the whole folder instead of one per missing file; the navigation still works.
    st.error(problem.message, icon=":material/folder_off:")
else:
    provenance.sidebar()  # which commit, params.yaml and date these results came from; stale warnings
    page.run()
