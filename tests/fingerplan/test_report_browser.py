"""Open report.html in headless Chromium and check that it really rendered.

The browser is driven over the Chrome DevTools protocol on ``--remote-debugging-pipe``
(JSON messages separated by NUL bytes on file descriptors 3 and 4), so nothing but
Debian's ``chromium`` is needed. The page is loaded, every image is decoded, the DOM is
inspected (images loaded, tables present, nothing fetched from outside the file) and a
full-page screenshot is checked for the colours of the renders.
"""

from __future__ import annotations

import base64
import fcntl
import io
import json
import os
import select
import shutil
import subprocess
import time

import numpy as np
import pytest
import trimesh

import fingerplan as fp
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.outputs import write_outputs

PARTS = ("spherical-7", "cylindrical-6", "flat-3", "mushroom-5", "mushroom-1")
TITLE = "fingerplan browser check"
VIEWPORT = (1280, 900)
MAX_PAGE_HEIGHT = 16_000

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--remote-debugging-pipe",
)

# Everything the page knows about itself once every image has been decoded.
PAGE_STATE_JS = """
(async () => {
  const images = Array.from(document.images);
  await Promise.all(images.map((img) => img.decode().catch(() => null)));
  const box = (el) => {
    const r = el.getBoundingClientRect();
    return [r.left + window.scrollX, r.top + window.scrollY, r.width, r.height];
  };
  return {
    title: document.title,
    readyState: document.readyState,
    text: document.body.innerText,
    headers: Array.from(document.querySelectorAll("th")).map((th) => th.textContent),
    tables: Array.from(document.querySelectorAll("table")).map((t) => ({
      rows: t.querySelectorAll("tbody tr").length,
      box: box(t),
    })),
    images: images.map((img) => ({
      alt: img.alt,
      scheme: img.src.split(":")[0],
      complete: img.complete,
      naturalWidth: img.naturalWidth,
      naturalHeight: img.naturalHeight,
      box: box(img),
    })),
    height: Math.ceil(document.documentElement.scrollHeight),
  };
})()
"""


def chromium_binary() -> str:
    """Return the Chromium executable, or fail the test saying how to install it."""
    for name in (os.environ.get("CHROMIUM"), "chromium", "chromium-browser"):
        path = name and shutil.which(name)
        if path:
            return path
    pytest.fail(
        "Chromium is needed for the report's browser test and was not found on PATH: "
        "install it with `apt-get install -y chromium` (`make test` does so when it can) "
        "or point the CHROMIUM environment variable at a Chromium or Chrome executable.",
        pytrace=False,
    )


class DevTools:
    """A headless Chromium driven over the DevTools protocol on a pipe.

    Parameters
    ----------
    binary : str
        The Chromium executable.
    profile : path
        A fresh user-data directory.
    log : path
        File for Chromium's own stderr.
    flags : sequence of str
        Chromium's flags (default :data:`FLAGS`).
    """

    def __init__(self, binary, profile, log, flags=FLAGS):
        commands_r, commands_w = os.pipe()
        replies_r, replies_w = os.pipe()
        # Keep the child's ends away from 3 and 4, so placing them there clobbers nothing.
        child_r = fcntl.fcntl(commands_r, fcntl.F_DUPFD_CLOEXEC, 10)
        child_w = fcntl.fcntl(replies_w, fcntl.F_DUPFD_CLOEXEC, 10)
        os.close(commands_r)
        os.close(replies_w)

        def on_fds_3_and_4():
            os.dup2(child_r, 3)
            os.dup2(child_w, 4)

        self.log = log
        self._log_file = open(log, "wb")
        self.process = subprocess.Popen(
            [binary, *flags, f"--user-data-dir={profile}", "about:blank"],
            stdin=subprocess.DEVNULL,
            stdout=self._log_file,
            stderr=self._log_file,
            preexec_fn=on_fds_3_and_4,
            close_fds=False,
        )
        os.close(child_r)
        os.close(child_w)
        self._send, self._recv = commands_w, replies_r
        self._buffer = b""
        self._id = 0
        self.events = []

    def _message(self, deadline) -> dict:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no answer from Chromium; its log: {self._log_tail()}")
            ready, _, _ = select.select([self._recv], [], [], left)
            if ready:
                chunk = os.read(self._recv, 1 << 20)
                if not chunk:
                    raise RuntimeError(f"Chromium closed the pipe; its log: {self._log_tail()}")
                self._buffer += chunk
        message, _, self._buffer = self._buffer.partition(b"\0")
        return json.loads(message)

    def call(self, method, params=None, session=None, timeout=30.0) -> dict:
        """Send one command and return its result; events that arrive meanwhile are kept."""
        self._id += 1
        request = {"id": self._id, "method": method, "params": params or {}}
        if session:
            request["sessionId"] = session
        payload = json.dumps(request).encode() + b"\0"
        while payload:
            payload = payload[os.write(self._send, payload) :]
        deadline = time.monotonic() + timeout
        while True:
            message = self._message(deadline)
            if message.get("id") == self._id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    def wait_for(self, method, session=None, timeout=30.0) -> dict:
        """Return the first event ``method`` (of ``session``), waiting for it if needed."""
        deadline = time.monotonic() + timeout
        seen = 0
        while True:
            for event in self.events[seen:]:
                if event.get("method") == method and event.get("sessionId") == session:
                    return event
            seen = len(self.events)
            self.events.append(self._message(deadline))

    def _log_tail(self) -> str:
        self._log_file.flush()
        with open(self.log, "rb") as f:
            return f.read()[-2000:].decode("utf-8", "replace")

    def close(self):
        """Close the browser, killing it if it does not quit in time."""
        try:
            self.call("Browser.close", timeout=5.0)
        except (OSError, RuntimeError, TimeoutError):
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=10)
        for fd in (self._send, self._recv):
            os.close(fd)
        self._log_file.close()


def load_page(browser: DevTools, url: str) -> tuple[dict, bytes, list]:
    """Load ``url`` in a new tab; return the page state, a full-page PNG and its requests."""
    target = browser.call("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = browser.call("Target.attachToTarget", {"targetId": target, "flatten": True})[
        "sessionId"
    ]
    for domain in ("Page", "Network", "Runtime"):
        browser.call(f"{domain}.enable", session=session)
    width, height = VIEWPORT
    metrics = {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}
    browser.call("Emulation.setDeviceMetricsOverride", metrics, session=session)
    browser.call("Page.navigate", {"url": url}, session=session)
    browser.wait_for("Page.loadEventFired", session=session)
    evaluate = {"expression": PAGE_STATE_JS, "awaitPromise": True, "returnByValue": True}
    result = browser.call("Runtime.evaluate", evaluate, session=session)
    assert "exceptionDetails" not in result, result["exceptionDetails"]
    state = result["result"]["value"]
    # Grow the viewport to the whole page, so one screenshot shows every image.
    metrics["height"] = min(max(state["height"], height), MAX_PAGE_HEIGHT)
    browser.call("Emulation.setDeviceMetricsOverride", metrics, session=session)
    result = browser.call("Runtime.evaluate", evaluate, session=session)
    state = result["result"]["value"]
    shot = browser.call("Page.captureScreenshot", {"format": "png"}, session=session)
    png = base64.b64decode(shot["data"])
    events = [e for e in browser.events if e.get("sessionId") == session]
    return state, png, events


def hue_masks(rgb: np.ndarray) -> dict:
    """Classify pixels (h, w, 3 uint8) as the renders' part orange or gripper blue."""
    x = rgb.astype(float) / 255.0
    high, low = x.max(axis=-1), x.min(axis=-1)
    chroma = high - low
    saturation = np.divide(chroma, high, out=np.zeros_like(high), where=high > 0)
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    safe = np.where(chroma > 0, chroma, 1.0)
    hue = (
        np.select(
            [high == r, high == g],
            [((g - b) / safe) % 6, (b - r) / safe + 2],
            (r - g) / safe + 4,
        )
        * 60.0
    )
    colourful = (saturation > 0.35) & (high > 0.25) & (chroma > 0.1)
    return {
        "orange": colourful & (hue > 18) & (hue < 45),
        "blue": colourful & (hue > 200) & (hue < 235),
        "red": colourful & ((hue < 8) | (hue > 350)),
    }


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """Plan a small family with two configurations and an ungrippable part, its grasps
    simulated; write it."""
    mp = pytest.MonkeyPatch()
    mp.setenv("FINGERPLAN_CACHE", str(tmp_path_factory.mktemp("cache")))
    parts = [spectrum_part(n.rsplit("-", 1)[0], int(n.rsplit("-", 1)[1])) for n in PARTS]
    # A 400 mm block is wider than any finger opens: the report must list it as missed.
    block = trimesh.creation.box((400.0, 400.0, 30.0))
    block.metadata["name"] = "wide-block"
    parts.append(block)
    settings = fp.Settings(time_limit=10.0, simulate="verify")
    plan = fp.plan_family(parts, "schunk-egl-90", "wbk-paper", settings)
    out = tmp_path_factory.mktemp("report")
    written = write_outputs(plan, out, report_title=TITLE)
    mp.undo()
    return plan, written


@pytest.fixture(scope="module")
def chromium() -> str:
    """The Chromium executable; looked up first, so a missing browser fails at once."""
    return chromium_binary()


@pytest.fixture(scope="module")
def page(chromium, report, tmp_path_factory):
    """Load the report in Chromium: (page state, screenshot RGB array, protocol events)."""
    from PIL import Image

    _, written = report
    work = tmp_path_factory.mktemp("chromium")
    browser = DevTools(chromium, work / "profile", work / "chromium.log")
    try:
        state, png, events = load_page(browser, written["report"].resolve().as_uri())
    finally:
        browser.close()
    (work / "screenshot.png").write_bytes(png)
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    return state, rgb, events


@pytest.mark.slow
def test_report_loads_every_image_and_table(report, page):
    plan, _ = report
    state, _, _ = page
    assert state["title"] == TITLE and state["readyState"] == "complete"
    assert plan.gripped >= 3 and len(plan.configurations) >= 2, plan
    # Two renders per configuration, the Pareto plot, a slip plot per configuration and
    # the frame strip of one simulated grasp (when offscreen GL works), all decoded, all
    # embedded.
    images = state["images"]
    frames = [img for img in images if img["alt"].startswith("frames ")]
    slips = [img for img in images if img["alt"].startswith("slip over time ")]
    assert len(slips) == len(plan.configurations)
    assert len(images) == 3 * len(plan.configurations) + 1 + len(frames)
    for img in images:
        assert img["complete"] and img["naturalWidth"] > 0 and img["naturalHeight"] > 0, img
        assert img["scheme"] == "data", img
        assert img["box"][2] > 100 and img["box"][3] > 50, img
    # Summary, per configuration its modules and parts, the missed parts, Pareto, timings.
    tables = state["tables"]
    assert len(tables) >= 4 + 2 * len(plan.configurations)
    assert all(t["rows"] > 0 and t["box"][2] > 0 for t in tables), tables
    for header in ("parts", "gripped", "right finger", "left finger", "utility", "seconds"):
        assert header in state["headers"], header
    text = state["text"]
    for config in plan.configurations:
        assert f"{config.id}: {config.configuration.label}" in text
    for part in plan.parts:
        assert part.name in text
    missed = [p for p in plan.parts if p.status != "gripped"]
    assert missed and "Parts not gripped" in text
    assert all(p.reason in text for p in missed)


@pytest.mark.slow
def test_report_shows_the_simulated_grasps(report, page):
    plan, _ = report
    state, _, _ = page
    text = state["text"]
    assert "Simulation" in text and "mujoco" in text
    for header in ("gripper's force", "required force", "half friction", "robustness"):
        assert header in state["headers"], header
    gripped = [p for p in plan.parts if p.status == "gripped"]
    assert gripped and all(p.simulation is not None for p in gripped)
    # Each simulated part's verdict at the gripper's force is on the page, in its row.
    rows = [line for line in text.splitlines() if line.split("\t")[0] in {p.name for p in gripped}]
    for p in gripped:
        assert any(line.startswith(p.name + "\t") and p.simulation.verdict in line
                   for line in rows), p.name  # fmt: skip
    frames = [img for img in state["images"] if img["alt"].startswith("frames ")]
    # Offscreen GL renders a strip here, or the page says why it could not.
    assert frames or "No frames of" in text
    for img in frames:
        assert img["naturalWidth"] > 4 * img["naturalHeight"], img  # a strip of frames


@pytest.mark.slow
def test_report_fetches_nothing_and_throws_nothing(report, page):
    _, written = report
    _, _, events = page
    requested = [
        e["params"]["request"]["url"] for e in events if e["method"] == "Network.requestWillBeSent"
    ]
    own = written["report"].resolve().as_uri()
    assert own in requested
    assert all(url == own or url.startswith("data:") for url in requested), requested
    failed = [e["params"] for e in events if e["method"] == "Network.loadingFailed"]
    assert not failed, failed
    thrown = [e["params"] for e in events if e["method"] == "Runtime.exceptionThrown"]
    assert not thrown, thrown


@pytest.mark.slow
def test_screenshot_shows_the_renders(report, page):
    plan, _ = report
    state, rgb, _ = page
    height = min(state["height"], MAX_PAGE_HEIGHT)
    assert rgb.shape[1] == VIEWPORT[0] and rgb.shape[0] >= min(height, VIEWPORT[1])
    # Not blank: the page varies and holds many colours.
    assert rgb.std() > 20
    quantised = (rgb[::2, ::2] // 16).astype(np.int32)
    codes = (quantised[..., 0] << 8) | (quantised[..., 1] << 4) | quantised[..., 2]
    assert len(np.unique(codes)) > 100
    # Each configuration's renders show the gripper in blue, its fingertips in red and
    # the part it grips in orange, inside the image boxes (not only in the legend).
    renders = [img for img in state["images"] if img["alt"].endswith(" view")]
    assert len(renders) == 2 * len(plan.configurations)
    for config in plan.configurations:
        share = {"orange": [], "blue": [], "red": []}
        for img in renders:
            if not img["alt"].startswith(f"{config.id} "):
                continue
            x, y, w, h = (int(round(v)) for v in img["box"])
            assert y + h <= rgb.shape[0], f"{img['alt']} lies outside the screenshot"
            masks = hue_masks(rgb[y : y + h, x : x + w])
            for colour, mask in masks.items():
                share[colour].append(mask.mean())
        assert len(share["blue"]) == 2, config.id
        assert min(share["blue"]) > 0.02, (config.id, share)
        assert max(share["red"]) > 0.002, (config.id, share)
        assert max(share["orange"]) > 0.005, (config.id, share)
    # Outside the images the page is mostly white paper with dark text.
    white = (rgb > 240).all(axis=-1).mean()
    assert 0.3 < white < 0.98, white
