"""The report's 3-D viewer and the assembly sheets, in headless Chromium.

The viewer draws with WebGL, which headless Chromium offers through SwiftShader (software):
the canvas of each configuration must show the part (orange) and the gripper (blue), turn
when dragged and zoom with the wheel, with nothing fetched. The assembly sheets must load
with a picture per step, break each finger onto its own A4 page in print, and print to a PDF
of A4 pages.
"""

from __future__ import annotations

import io
import re
import time

import numpy as np
import pytest

from fingerplan.outputs import write_outputs
from fingerplan.report.pdf import chromium, print_pdf

from .test_report_browser import FLAGS, DevTools, chromium_binary, hue_masks, load_page

WEBGL = tuple(f for f in FLAGS if f != "--disable-gpu") + (
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
)
NO_WEBGL = (*FLAGS, "--disable-webgl", "--disable-3d-apis")

CANVASES_JS = """
JSON.stringify(Array.from(document.querySelectorAll('.viewer canvas')).map((c) => {
  const r = c.getBoundingClientRect();
  return {state: c.dataset.state || '', camera: c.dataset.camera || '',
          box: [r.left + window.scrollX, r.top + window.scrollY, r.width, r.height]};
}))
"""


@pytest.fixture(scope="module")
def written(two_plan, tmp_path_factory):
    out = tmp_path_factory.mktemp("viewer")
    chromium_binary()  # a missing browser fails here, saying how to install it
    return write_outputs(two_plan, out, report_title="viewer check", pdf=True)


def _session(browser, events):
    return next(e["sessionId"] for e in events if e.get("sessionId"))


def _canvases(browser, session) -> list:
    import json

    result = browser.call(
        "Runtime.evaluate", {"expression": CANVASES_JS, "returnByValue": True}, session=session
    )
    return json.loads(result["result"]["value"])


def _shot(browser, session) -> np.ndarray:
    import base64

    from PIL import Image

    shot = browser.call("Page.captureScreenshot", {"format": "png"}, session=session)
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(shot["data"]))).convert("RGB"))


def _wait_drawn(browser, session, count, timeout=60.0) -> list:
    deadline = time.monotonic() + timeout
    while True:
        canvases = _canvases(browser, session)
        if len(canvases) == count and all(c["state"] == "drawn" for c in canvases):
            return canvases
        assert time.monotonic() < deadline, canvases
        time.sleep(0.2)


@pytest.mark.slow
def test_each_configuration_turns_and_zooms_in_3d(two_plan, written, tmp_path):
    browser = DevTools(chromium_binary(), tmp_path / "profile", tmp_path / "log", WEBGL)
    try:
        state, _, events = load_page(browser, written["report"].resolve().as_uri())
        session = _session(browser, events)
        canvases = _wait_drawn(browser, session, len(two_plan.configurations))
        # Scroll to the first viewer: screenshots are of the viewport.
        rgb = None
        for k, canvas in enumerate(canvases):
            x, y, w, h = (int(round(v)) for v in canvas["box"])
            browser.call(
                "Runtime.evaluate", {"expression": f"window.scrollTo(0, {y})"}, session=session
            )
            time.sleep(0.2)
            top = int(
                browser.call(
                    "Runtime.evaluate",
                    {"expression": "window.scrollY", "returnByValue": True},
                    session=session,
                )["result"]["value"]
            )
            rgb = _shot(browser, session)
            area = rgb[y - top : y - top + h, x : x + w]
            assert area.size and area.std() > 10, f"canvas {k} is blank"
            masks = hue_masks(area)
            # The part is orange and the gripper blue, inside the canvas.
            assert masks["orange"].mean() > 0.002, (k, masks["orange"].mean())
            assert masks["blue"].mean() > 0.01, (k, masks["blue"].mean())
            if k == 0:
                before, camera = area.copy(), canvas["camera"]
                cx, cy = x + w // 2, y - top + h // 2
                for kind, dx, buttons in (
                    ("mousePressed", 0, 1),
                    ("mouseMoved", 60, 1),
                    ("mouseMoved", 160, 1),
                    ("mouseReleased", 160, 0),
                ):
                    event = {"type": kind, "x": cx + dx, "y": cy, "button": "left"}
                    event.update(buttons=buttons, clickCount=1)
                    browser.call("Input.dispatchMouseEvent", event, session=session)
                time.sleep(0.3)
                turned = _canvases(browser, session)[0]["camera"]
                assert turned != camera, "dragging did not turn the view"
                after = _shot(browser, session)[y - top : y - top + h, x : x + w]
                assert np.abs(after.astype(int) - before.astype(int)).mean() > 1.0
                wheel = {"type": "mouseWheel", "x": cx, "y": cy, "deltaX": 0, "deltaY": -400}
                browser.call("Input.dispatchMouseEvent", wheel, session=session)
                time.sleep(0.3)
                zoomed = _canvases(browser, session)[0]["camera"]
                p0 = np.array(turned.split(","), float)
                p1 = np.array(zoomed.split(","), float)
                assert not np.allclose(p0, p1), "the wheel did not zoom"
        requested = [
            e["params"]["request"]["url"]
            for e in browser.events
            if e.get("method") == "Network.requestWillBeSent"
        ]
        own = written["report"].resolve().as_uri()
        assert all(url == own or url.startswith("data:") for url in requested)
        thrown = [e for e in browser.events if e.get("method") == "Runtime.exceptionThrown"]
        assert not thrown, thrown
        assert "three.js 0.170.0" in state["text"]
    finally:
        browser.close()


@pytest.mark.slow
def test_without_webgl_the_report_says_so_and_throws_nothing(two_plan, written, tmp_path):
    browser = DevTools(chromium_binary(), tmp_path / "profile", tmp_path / "log", NO_WEBGL)
    try:
        state, _, events = load_page(browser, written["report"].resolve().as_uri())
        session = _session(browser, events)
        deadline = time.monotonic() + 30
        while True:
            canvases = _canvases(browser, session)
            if all(c["state"] in ("drawn", "no-webgl") for c in canvases):
                break
            assert time.monotonic() < deadline, canvases
            time.sleep(0.2)
        thrown = [e for e in browser.events if e.get("method") == "Runtime.exceptionThrown"]
        assert not thrown, thrown
        if any(c["state"] == "no-webgl" for c in canvases):
            text = browser.call(
                "Runtime.evaluate",
                {"expression": "document.body.innerText", "returnByValue": True},
                session=session,
            )["result"]["value"]
            assert "needs WebGL" in text
    finally:
        browser.close()


SHEET_JS = """
(async () => {
  const images = Array.from(document.images);
  await Promise.all(images.map((img) => img.decode().catch(() => null)));
  const sections = Array.from(document.querySelectorAll('section.finger'));
  return JSON.stringify({
    steps: document.querySelectorAll('.step').length,
    images: images.map((i) => [i.alt, i.complete && i.naturalWidth > 0]),
    breaks: sections.map((s) => getComputedStyle(s).breakBefore),
    text: document.body.innerText,
  });
})()
"""


@pytest.mark.slow
def test_assembly_sheets_print_to_a4(two_plan, written, tmp_path):
    import json

    configs = two_plan.configurations
    fingers = 2 * len(configs)
    steps = sum(2 * len(c.configuration.right_modules) for c in configs)
    browser = DevTools(chromium_binary(), tmp_path / "profile", tmp_path / "log")
    try:
        _, _, events = load_page(browser, written["assembly"].resolve().as_uri())
        session = _session(browser, events)
        browser.call("Emulation.setEmulatedMedia", {"media": "print"}, session=session)
        result = browser.call(
            "Runtime.evaluate",
            {"expression": SHEET_JS, "awaitPromise": True, "returnByValue": True},
            session=session,
        )
        sheet = json.loads(result["result"]["value"])
    finally:
        browser.close()
    # A picture and a numbered instruction per module of each finger, all decoded.
    assert sheet["steps"] == steps and len(sheet["images"]) == steps
    assert all(ok for _, ok in sheet["images"]), sheet["images"]
    # In print, every finger (and each changeover) after the first starts a page.
    assert sheet["breaks"][0] != "page" and set(sheet["breaks"][1:]) == {"page"}
    assert len(sheet["breaks"]) == fingers + len(configs) - 1
    for c in configs:
        for module in c.configuration.right_modules:
            assert module in sheet["text"]
    assert "Lock its bolt" in sheet["text"] and "pointing down, towards the part" in sheet["text"]
    # The PDF: A4 pages (595 x 842 pt), at least one per finger.
    pdf = written["assembly_pdf"].read_bytes()
    assert pdf.startswith(b"%PDF-")
    pages = re.findall(rb"/Type\s*/Page[^s]", pdf)
    boxes = {
        tuple(round(float(v)) for v in m.split())
        for m in re.findall(rb"/MediaBox\s*\[([^\]]+)\]", pdf)
    }
    assert len(pages) >= fingers and boxes == {(0, 0, 595, 842)}, (len(pages), boxes)


def test_printing_without_chromium_says_what_to_do(tmp_path, monkeypatch):
    from fingerplan.model import InputError

    page = tmp_path / "page.html"
    page.write_text("<p>hello</p>")
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CHROMIUM", raising=False)
    assert chromium() is None
    with pytest.raises(InputError, match="Chromium was not found"):
        print_pdf(page, tmp_path / "page.pdf")
