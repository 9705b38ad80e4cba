"""How long each dashboard page takes to render in a real browser (headless Chromium), cold and with a warm cache.

    python benchmarks/app_render.py [--results results] [--repeats 3]

Serves ``streamlit run app/main.py`` on ``--results`` (default: the committed ``results/``), loads each page
fresh (a new browser session: the frontend boots; the first visit also parses the files) and then switches to
it ``--repeats`` times from another page by its sidebar link (warm: the ``(path, mtime)`` cache holds the
files), and prints seconds until the page's title shows, the script run is over, nothing is a loading
skeleton and every visible chart has drawn. The target is <= 2 s per page when warm.
Not a test: the time depends on the machine (the shared 2-core CPU here).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT / "tests" / "browser"))
from test_screenshot import READY_JS, Page, chromium, page_drawn, streamlit_server  # noqa: E402

PAGES = {
    "Overview": "",
    "Experts & demos": "experts",
    "Training curves": "curves",
    "Rewards": "rewards",
    "Environment recovery": "recovery",
    "Transfer over families": "family",
    "Sweeps": "sweeps",
}
STABLE_S = 0.3  # the ready state must hold this long (it is subtracted from the time)
POLL_S = 0.05


CLICK_JS = """(() => {
  const links = [...document.querySelectorAll('[data-testid="stSidebarNavLink"]')];
  const link = links.find(a => a.innerText.trim().endsWith(%s));
  if (link) link.click();
  return Boolean(link);
})()"""
TITLE_JS = "(() => { const h = document.querySelector('h1'); return h ? h.innerText.trim() : null; })()"


def render_seconds(page: Page, url: str | None, title: str, timeout: float = 120) -> float:
    """Seconds until the page titled ``title`` is ready (see the module docstring): a fresh load of ``url`` in a
    new tab session, or (``url`` None) a click on its sidebar link, as a user switches pages."""
    if url is not None:
        page.call("Page.navigate", url="about:blank")
    start = time.monotonic()
    if url is not None:
        page.call("Page.navigate", url=url)
    elif not page.evaluate(CLICK_JS % json.dumps(title)):
        raise RuntimeError(f"no sidebar link {title!r}")
    ready_since, previous = None, None
    while time.monotonic() - start < timeout:
        state = page.evaluate(READY_JS)
        ready = page_drawn(state) and page.evaluate(TITLE_JS) == title
        if ready and state == previous:
            if ready_since is not None and time.monotonic() - ready_since >= STABLE_S:
                return ready_since - start
        else:
            ready_since = time.monotonic() if ready else None
        previous = state
        time.sleep(POLL_S)
    raise TimeoutError(f"{url} was not ready within {timeout} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=REPO_ROOT / "results")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        server = streamlit_server(args.results.resolve(), tmp_path / "streamlit.log")
        with server as url, chromium(tmp_path / "profile") as page:
            print(f"results: {args.results.resolve()}")
            warm_title = f"switch, warm s (median of {args.repeats})"
            print(f"{'page':<18} {'fresh load s':>12} {warm_title:>32} {'max':>6}")
            for title, path in PAGES.items():
                cold = render_seconds(page, f"{url}/{path}", title)
                warm = []
                for _ in range(args.repeats):
                    other = "Rewards" if title != "Rewards" else "Overview"
                    render_seconds(page, None, other)
                    warm.append(render_seconds(page, None, title))
                verdict = "ok" if statistics.median(warm) <= 2.0 else "over 2 s"
                print(f"{title:<18} {cold:>12.2f} {statistics.median(warm):>32.2f} {max(warm):>6.2f}  {verdict}")


if __name__ == "__main__":
    main()
