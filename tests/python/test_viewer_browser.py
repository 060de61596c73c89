"""The live viewer in a real headless browser (Debian's chromium, software WebGL).

Starts the viewer on loopback (a free port, untrained arms: no training needed), loads the page in
headless chromium driven over the DevTools protocol, screenshots it, checks that the robots are
drawn (the robot region changes when the arm meshes are hidden, and is not a flat canvas), then
changes w_L and checks that the sampled action shown in the page changes. Every wait is bounded;
chromium and the server are stopped in ``finally``.
"""
import base64
import io
import json
import os
import shutil
import subprocess
import tempfile
import time
import urllib.request

import numpy as np
import pytest

from energyaction import render

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (make sysdeps-viewer)"),
    pytest.mark.skipif(render.egl_unavailable_reason() is not None, reason="no EGL for the expert's scene"),
]

#: chromium flags: headless, no GPU -> WebGL through ANGLE on SwiftShader (opt-in since Chrome 139).
FLAGS = ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--no-first-run", "--no-default-browser-check",
         "--disable-extensions", "--disable-background-networking", "--mute-audio", "--hide-scrollbars",
         "--window-size=960,640", "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0"]


class Page:
    """Minimal DevTools-protocol client of one page (websockets' sync client)."""

    def __init__(self, ws_url: str):
        from websockets.sync.client import connect
        self.ws = connect(ws_url, max_size=64 * 2 ** 20, open_timeout=20)
        self.next_id = 0

    def call(self, method: str, timeout: float = 30.0, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        end = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(0.1, end - time.monotonic())))
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg["result"]

    def eval(self, expr: str):
        return self.call("Runtime.evaluate", expression=expr, returnByValue=True)["result"].get("value")

    def screenshot(self) -> np.ndarray:
        from PIL import Image
        png = base64.b64decode(self.call("Page.captureScreenshot", format="png", timeout=60)["data"])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)

    def close(self):
        self.ws.close()


def _wait(pred, timeout: float, what: str, interval: float = 0.25):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def _start_chromium(url: str, profile: str):
    proc = subprocess.Popen([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", url], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    port_file = os.path.join(profile, "DevToolsActivePort")
    _wait(lambda: os.path.exists(port_file) and open(port_file).read().strip(), 30, "chromium's DevTools port")
    port = int(open(port_file).read().split()[0])

    def page_ws():
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
            pages = [t for t in json.load(r) if t.get("type") == "page"]
        return pages[0]["webSocketDebuggerUrl"] if pages else None
    return proc, Page(_wait(page_ws, 20, "the page target"))


def _action_text(page) -> str:
    txt = page.eval("document.body ? document.body.innerText : ''") or ""
    i = txt.find("sampled action")
    return txt[i:i + 160] if i >= 0 else ""


def test_viewer_page_draws_robots_and_follows_controls():
    from energyaction.viewer import Viewer
    viewer = Viewer("dual_push_buttons", models=None, port=0, landscape=False, speed=0.0)
    proc = page = None
    profile = tempfile.mkdtemp(prefix="ea_chromium_")
    try:
        assert viewer.host == "127.0.0.1"
        proc, page = _start_chromium(viewer.url, profile)
        _wait(lambda: "sampled action" in (page.eval("document.body ? document.body.innerText : ''") or ""), 60,
              "the viewer's GUI in the page")
        _wait(lambda: page.eval("document.querySelector('canvas') !== null"), 30, "the WebGL canvas")
        time.sleep(4.0)   # let three.js draw the meshes with SwiftShader
        shown = page.screenshot()
        h, w, _ = shown.shape
        # Robot region: the middle of the 3-D canvas (the GUI panel is on the right).
        region = (slice(int(0.15 * h), int(0.85 * h)), slice(int(0.05 * w), int(0.6 * w)))
        arm_meshes = [viewer._meshes[k] for k, (body, _, _) in enumerate(viewer._links)
                      if viewer.session.world.is_arm_body(body)]
        assert len(arm_meshes) > 10
        for m in arm_meshes:
            m.visible = False
        time.sleep(3.0)
        hidden = page.screenshot()
        for m in arm_meshes:
            m.visible = True
        diff = np.abs(shown[region] - hidden[region]).max(axis=2)
        changed = float((diff > 24).mean())
        spread = float(shown[region].std())
        assert changed > 0.01, f"robot region: only {changed:.4f} of the pixels depend on the arm meshes"
        assert spread > 8.0, f"robot region is nearly flat (std {spread:.1f}): blank canvas?"

        before = _wait(lambda: _action_text(page), 20, "the sampled action text")
        a0 = viewer.view.action.copy()
        viewer._w_left.value = 0.0           # the w_L slider (same callback as a browser edit)
        assert not np.allclose(viewer.view.action, a0)
        after = _wait(lambda: (t := _action_text(page)) != before and t, 30, "the page to show the new action")
        assert f"{viewer.view.action[0]:+.3f}" in after or f"{viewer.view.action[8]:+.3f}" in after
    finally:
        if page is not None:
            page.close()
        if proc is not None:
            proc.kill()
            proc.wait(timeout=20)
        viewer.close()
        shutil.rmtree(profile, ignore_errors=True)
