"""The dashboard in a real browser: serve it on synthetic results, load it in headless Chromium, screenshot.

Chromium's own ``--screenshot --virtual-time-budget=20000`` does not wait for Streamlit: it returned after
about 4 s of wall time with only the grey loading skeleton (virtual time runs ahead while the page waits on
the app's WebSocket). So this test drives Chromium over the DevTools protocol and waits until the script run
is over and every visible plotly chart has drawn its traces, then checks the pixels inside the charts.

``EVIL_UPDATE_SCREENSHOT=1 pytest tests/browser`` also copies the shot to ``docs/dashboard.png``.
"""

from __future__ import annotations

import base64
import io
import itertools
import json
import math
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from websockets.sync.client import ClientConnection, connect

REPO_ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO_ROOT / "tests" / "app"))
from synthetic_results import write_synthetic_results  # noqa: E402
from synthetic_sweeps import expected_value, write_synthetic_sweep  # noqa: E402

CHROMIUM = Path("/usr/bin/chromium")
WIDTH, HEIGHT = 1400, 1850  # tall enough for the first tab's demos and curve
DOCS_SCREENSHOT = REPO_ROOT / "docs" / "dashboard.png"

# Ready = the script run has finished, nothing is a loading skeleton, and every visible plotly chart has an
# SVG with drawn traces. Returns the state plus the visible charts' boxes for the pixel check.
READY_JS = """(() => {
  const app = document.querySelector('[data-testid="stApp"]');
  const plots = [...document.querySelectorAll('.js-plotly-plot')].filter(p => p.offsetParent !== null);
  return {
    script: app ? app.dataset.testScriptState : null,
    connection: app ? app.dataset.testConnectionState : null,
    skeletons: document.querySelectorAll('[data-testid="stSkeleton"], [data-testid="stAppSkeleton"]').length,
    exceptions: [...document.querySelectorAll('[data-testid="stException"]')].map(e => e.innerText),
    errors: [...document.querySelectorAll('[data-testid="stAlertContentError"]')].map(e => e.innerText),
    tables: document.querySelectorAll('[data-testid="stDataFrame"]').length,
    static_tables: [...document.querySelectorAll('[data-testid="stTable"] table')].map(
      t => [...t.rows].map(r => [...r.cells].map(c => c.innerText.trim()))),
    plots: plots.length,
    drawn: plots.filter(p => p.querySelector('.main-svg .trace, .main-svg .hm')).length,
    boxes: plots.map(p => { const r = p.getBoundingClientRect(); return [r.x, r.y, r.width, r.height]; }),
  };
})()"""
# The Sweeps page's metric-against-param chart as plotly holds it: each mean line's x, y and the runs behind it.
SWEEP_JS = """(() => { try {
  return [...document.querySelectorAll('.js-plotly-plot')].flatMap(p => p._fullData || [])
    .filter(t => t.mode === 'lines+markers')
    .map(t => ({x: Array.from(t.x), y: Array.from(t.y), runs: Array.from(t.customdata, c => c[2])}));
} catch (e) { return String(e); } })()"""


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _stop(process: subprocess.Popen) -> None:
    """Stop a process started here in its own session, with whatever helpers it spawned."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@contextmanager
def streamlit_server(results: Path, log: Path, repo: Path | None = None) -> Iterator[str]:
    """``streamlit run app/main.py`` (the user's command) on a free local port; yields the base URL."""
    port = _free_port()
    streamlit = Path(sys.executable).with_name("streamlit")
    command = [str(streamlit) if streamlit.exists() else "streamlit", "run", "app/main.py"]
    command += ["--server.headless", "true", "--server.port", str(port), "--server.address", "127.0.0.1"]
    command += ["--server.fileWatcherType", "none"]
    env = {**os.environ, "EVIL_RESULTS": str(results)}
    if repo is not None:
        env["EVIL_REPO"] = str(repo)  # the Sweeps page's dvc experiments
    with log.open("wb") as out:
        process = subprocess.Popen(
            command, cwd=REPO_ROOT, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            if process.poll() is not None:
                pytest.fail(f"streamlit exited with {process.returncode}:\n{log.read_text()}")
            try:
                with urllib.request.urlopen(f"{url}/_stcore/health", timeout=2) as response:
                    if response.read().strip() == b"ok":
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"streamlit did not serve {url} within 90 s:\n{log.read_text()}")
            time.sleep(0.3)
        yield url
    finally:
        _stop(process)


def page_drawn(state: dict) -> bool:
    """READY_JS's state of a page that is done: script finished, connected, no skeletons, every plot drawn."""
    return (
        state["script"] == "notRunning"
        and state["connection"] == "CONNECTED"
        and state["skeletons"] == 0
        and state["drawn"] == state["plots"]
    )


class Page:
    """A minimal DevTools-protocol client for one browser tab."""

    def __init__(self, socket_: ClientConnection):
        self._socket = socket_
        self._ids = itertools.count(1)
        self.requests: list[str] = []  # every URL the page asked for (Network.requestWillBeSent)

    def call(self, method: str, **params) -> dict:
        message_id = next(self._ids)
        self._socket.send(json.dumps({"id": message_id, "method": method, "params": params}))
        while True:  # events arrive interleaved with replies; only our reply matters
            message = json.loads(self._socket.recv(timeout=60))
            if message.get("method") == "Network.requestWillBeSent":
                self.requests.append(message["params"]["request"]["url"])
            if message.get("id") == message_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message["result"]

    def evaluate(self, expression: str):
        return self.call("Runtime.evaluate", expression=expression, returnByValue=True)["result"].get("value")

    def load(self, url: str, timeout: float = 120) -> dict:
        """Navigate and wait until the app is ready and has stayed the same for two polls."""
        self.call("Page.navigate", url=url)
        deadline, previous = time.monotonic() + timeout, None
        while time.monotonic() < deadline:
            time.sleep(0.5)
            state = self.evaluate(READY_JS)
            ready = page_drawn(state)
            if ready and state == previous:
                return state
            previous = state if ready else None
        pytest.fail(f"{url} was not ready within {timeout:.0f} s; last state: {state}")

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])


@contextmanager
def chromium(profile: Path) -> Iterator[Page]:
    profile.mkdir()
    command = [
        str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--hide-scrollbars", f"--user-data-dir={profile}", f"--window-size={WIDTH},{HEIGHT}",
        "--remote-debugging-port=0", "about:blank",
    ]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        port_file = profile / "DevToolsActivePort"  # Chromium writes the port it picked here
        deadline = time.monotonic() + 60
        while not (port_file.exists() and port_file.read_text().strip()):
            if process.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"chromium did not start its DevTools endpoint (exit code {process.poll()})")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as response:
            tab = next(t for t in json.load(response) if t["type"] == "page")
        with connect(tab["webSocketDebuggerUrl"], max_size=None) as socket_:
            page = Page(socket_)
            page.call("Network.enable")
            page.call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT, deviceScaleFactor=1,
                      mobile=False)  # fmt: skip
            yield page
    finally:
        _stop(process)


def _rgb(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def _colours(pixels: np.ndarray) -> int:
    flat = pixels.reshape(-1, 3)
    return len(np.unique((flat[:, 0] << 16) | (flat[:, 1] << 8) | flat[:, 2]))


def _is_local(url: str) -> bool:
    scheme, _, rest = url.partition(":")
    if scheme in ("data", "blob", "about"):
        return True
    host = urllib.parse.urlsplit(url).hostname
    return host in ("127.0.0.1", "localhost", "::1")


def _expected(results: Path, stage: str, env: str, method: str, dynamics: str) -> str:
    """A matrix cell from summary.json: normalised return, mean ± standard error (n seeds)."""
    rows = json.loads((results / "summary.json").read_text())["rows"]
    values = [r["normalized_return"] for r in rows if (r["stage"], r["env"], r["method"], r["dynamics"]) == (
        stage, env, method, dynamics)]  # fmt: skip
    mean, se = statistics.mean(values), statistics.stdev(values) / math.sqrt(len(values))
    return f"{mean:.4g} ± {se:.2g} (n={len(values)})"


def test_dashboard_renders_in_chromium(tmp_path):
    if not CHROMIUM.exists():
        pytest.fail(f"{CHROMIUM} is missing: `bash .ci/run` installs it (apt-get install -y chromium)")
    results = write_synthetic_results(tmp_path / "results")
    repo = write_synthetic_sweep(tmp_path / "sweep")  # two real `dvc exp run` experiments
    with (
        streamlit_server(results, tmp_path / "streamlit.log", repo) as url,
        chromium(tmp_path / "profile") as page,
    ):
        # A deep link first, on a fresh server: this is what broke when the pages lived in app/pages/.
        experts = page.load(f"{url}/experts")
        shot = page.screenshot()
        overview = page.load(url)
        overview_shot = page.screenshot()
        sweeps = page.load(f"{url}/sweeps")
        sweeps_shot = page.screenshot()
        sweep_lines = page.evaluate(SWEEP_JS)
        recovery = page.load(f"{url}/recovery")
        (tmp_path / "recovery.png").write_bytes(page.screenshot())
        family = page.load(f"{url}/family")
        (tmp_path / "family.png").write_bytes(page.screenshot())
        sidebar = page.evaluate("document.querySelector('[data-testid=\"stSidebar\"]').innerText")
        page.evaluate("1")  # read the last network events
        requests = list(page.requests)

    (tmp_path / "dashboard.png").write_bytes(shot)
    (tmp_path / "overview.png").write_bytes(overview_shot)
    (tmp_path / "sweeps.png").write_bytes(sweeps_shot)
    outside = [u for u in requests if not _is_local(u)]
    assert requests and not outside, f"the page fetched from outside localhost: {outside}"
    pages = (("Experts & demos", experts), ("Overview", overview), ("Sweeps", sweeps), ("Recovery", recovery),
             ("Families", family))  # fmt: skip
    for name, state in pages:
        assert not state["exceptions"] and not state["errors"], (name, state)
    # Overview: the recovered parameters and the long table (data frames), the two comparison matrices and the
    # references (static tables), a bar chart beside each matrix; the matrices' cells as summary.json gives them.
    assert (
        overview["tables"] == 2 and len(overview["static_tables"]) == 3 and overview["plots"] == 2 == overview["drawn"]
    ), overview
    matrix = overview["static_tables"][0]
    header = matrix[0]
    assert header[:5] == ["env", "dynamics", "EvIL", "BC", "AIRL"], header
    cells = {(r[0], r[1]): dict(zip(header, r, strict=True)) for r in matrix[1:]}
    assert cells[("gridworld", "test")]["BC"] == _expected(results, "transfer", "gridworld", "bc", "test")
    assert cells[("reacher", "train")]["EvIL"].removeprefix("★ ") == _expected(
        results, "online", "reacher", "evil", "train"
    )
    # Sweeps: the experiments table and the points table; one chart, drawn: both experiments and the baseline at
    # their sigma, each the mean over seeds of the stage's made-up train rows.
    assert sweeps["tables"] == 2 and sweeps["plots"] == 1 == sweeps["drawn"], sweeps
    assert isinstance(sweep_lines, list) and len(sweep_lines) == 1, sweep_lines
    (line,) = sweep_lines
    assert line["x"] == [0.03, 0.1, 0.3] and line["runs"] == ["sigma-0.03", "master (baseline)", "sigma-0.3"], line
    for sigma, y in zip(line["x"], line["y"], strict=True):
        assert y == pytest.approx(statistics.mean(expected_value(sigma, seed, "train") for seed in (0, 1, 2)))
    sweep_pixels = _rgb(sweeps_shot)
    for x, y, width, height in sweeps["boxes"]:
        chart = sweep_pixels[int(y) : int(y + height), int(x) : int(x + width)]
        assert chart.size and (chart.max(axis=2) - chart.min(axis=2) > 80).mean() > 0.001, "sweep chart not drawn?"
    # Environment recovery, first tab (Pointmass with the obstacle): the arena, both reward fields and the estimates
    # over generations, all drawn; the per-seed, mean and per-generation tables of all three tabs are in the DOM.
    # The sidebar names the commit the synthetic provenance.json records (every page has it).
    assert recovery["plots"] == 4 == recovery["drawn"] and recovery["tables"] == 8, recovery
    assert "Made from commit 0123456789" in sidebar, sidebar
    # Transfer over families, first tab (Gridworld): the box over members, the curve against wall density and the
    # 4 worst members beside the true-reward judge's paths (8 layouts), all drawn; the median/IQR table per tab.
    assert family["plots"] == 10 == family["drawn"] and family["tables"] == 2, family
    # The first tab shows three gridworld demos (train, validation, test layouts) and one training curve.
    assert experts["tables"] == 1 and experts["plots"] == 4 == experts["drawn"], experts

    pixels = _rgb(shot)
    assert pixels.shape == (HEIGHT, WIDTH, 3)
    assert _colours(pixels) > 1000, "the screenshot has hardly any colours: is it blank?"
    assert (pixels.min(axis=2) < 235).mean() > 0.02, "the screenshot is almost all white"
    for x, y, width, height in experts["boxes"]:
        chart = pixels[int(y) : int(y + height), int(x) : int(x + width)]
        saturated = (chart.max(axis=2) - chart.min(axis=2) > 80).mean()
        assert chart.size and _colours(chart) > 200 and saturated > 0.002, (
            f"chart at {(x, y)} drew {_colours(chart)} colours, {saturated:.4f} saturated: not rendered?"
        )

    if os.environ.get("EVIL_UPDATE_SCREENSHOT") == "1":
        DOCS_SCREENSHOT.parent.mkdir(exist_ok=True)
        shutil.copyfile(tmp_path / "dashboard.png", DOCS_SCREENSHOT)
