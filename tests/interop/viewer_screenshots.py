"""Opens a grapple .rrd in Rerun's own web viewer (the `rerun` CLI of rerun-sdk 0.36.3,
`rerun --serve-web FILE.rrd`) in headless Chromium driven by Playwright, and saves
screenshots of the Scene and of the Mass, Inertia error and Residuals tabs.

Usage: python viewer_screenshots.py RERUN_BIN FILE.rrd OUT_DIR [CHROMIUM]

Prints one JSON object: the screenshots written, the console messages at level error, the
requests that failed, and whether the viewer settled (two identical frames in a row).
CHROMIUM defaults to /usr/bin/chromium (Debian's package); Playwright's own browser
download is never used. WebGL runs on SwiftShader (software), which the viewer warns about.
Requests to hosts other than the local viewer (its analytics, a web font, the examples
manifest) are answered locally with an empty 204, so an offline machine logs no errors.
"""

import base64
import hashlib
import json
import os
import socket
import signal
import subprocess
import sys
import time
import urllib.request
from urllib.parse import quote, urlparse

from playwright.sync_api import sync_playwright

WIDTH, HEIGHT = 1600, 1000
# Tab positions in the viewer's tab bar at WIDTH x HEIGHT with grapple's blueprint (side
# panels collapsed): the centre of each tab's title, CSS pixels (the viewer draws on a
# canvas, so there is no element to click). GRAPPLE_TAB_POSITIONS (JSON) overrides them.
TAB_POSITIONS = {"mass": [682, 40], "inertia_error": [918, 40], "residuals": [1012, 40]}


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_http(url, seconds):
    end = time.time() + seconds
    while time.time() < end:
        try:
            urllib.request.urlopen(url, timeout=2).read(16)
            return True
        except OSError:
            time.sleep(0.3)
    return False


def capture(cdp, path=None):
    data = base64.b64decode(cdp.send("Page.captureScreenshot", {"format": "png"})["data"])
    if path:
        with open(path, "wb") as f:
            f.write(data)
    return data


def settle(cdp, first_wait, timeout, every=4.0):
    """Waits until two screenshots `every` s apart are identical; True if they were."""
    time.sleep(first_wait)
    end = time.time() + timeout
    last = hashlib.sha256(capture(cdp)).digest()
    while time.time() < end:
        time.sleep(every)
        h = hashlib.sha256(capture(cdp)).digest()
        if h == last:
            return True
        last = h
    return False


def main():
    rerun, rrd, out = sys.argv[1], sys.argv[2], sys.argv[3]
    chromium = sys.argv[4] if len(sys.argv) > 4 else "/usr/bin/chromium"
    tab_positions = dict(TAB_POSITIONS, **json.loads(os.environ.get("GRAPPLE_TAB_POSITIONS", "{}")))
    os.makedirs(out, exist_ok=True)
    web, grpc = free_port(), free_port()
    env = dict(os.environ, CI=os.environ.get("CI", "false"))
    server = subprocess.Popen(
        [rerun, "--serve-web", "--web-viewer-port", str(web), "--port", str(grpc),
         "--hide-welcome-screen", rrd],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
        # Its own process group: the pip `rerun` entry point is a wrapper that starts the
        # real viewer binary as a child, which a terminate() of the wrapper leaves running.
        start_new_session=True,
    )
    result = {"screenshots": {}, "console_errors": [], "failed_requests": [], "settled": {}}
    try:
        if not wait_http(f"http://127.0.0.1:{web}/", 60):
            raise SystemExit("the web viewer did not answer on port %d" % web)
        proxy = quote(f"rerun+http://127.0.0.1:{grpc}/proxy", safe="")
        url = f"http://127.0.0.1:{web}/?url={proxy}"
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=chromium,
                headless=True,
                args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                      "--ignore-gpu-blocklist", "--no-sandbox"],
            )
            page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
            console = []
            page.on("console", lambda m: console.append((m.type, m.text)))
            page.on("pageerror", lambda e: console.append(("error", f"page error: {e}")))
            page.on("requestfailed", lambda r: result["failed_requests"].append(r.url))

            def route(r):
                host = urlparse(r.request.url).hostname
                if host in ("127.0.0.1", "localhost"):
                    r.continue_()
                else:
                    r.fulfill(status=204, body="")

            page.route("**/*", route)
            cdp = page.context.new_cdp_session(page)
            page.goto(url)
            result["settled"]["scene"] = settle(cdp, 20.0, float(os.environ.get("GRAPPLE_VIEWER_TIMEOUT", "900")))
            path = os.path.join(out, "scene.png")
            capture(cdp, path)
            result["screenshots"]["scene"] = path
            for key in ("mass", "inertia_error", "residuals"):
                if key in tab_positions:
                    x, y = tab_positions[key]
                    page.mouse.click(x, y)
                    result["settled"][key] = settle(cdp, 2.0, 120.0)
                path = os.path.join(out, f"{key}.png")
                capture(cdp, path)
                result["screenshots"][key] = path
            browser.close()
        result["console_errors"] = [t for (k, t) in console if k == "error"]
        result["console_warnings"] = [t for (k, t) in console if k == "warning"]
    finally:
        stop_group(server)
    json.dump(result, sys.stdout, indent=1)


def stop_group(server):
    """Stops the viewer's whole process group: SIGTERM, then SIGKILL after 10 s."""
    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 5)):
        try:
            os.killpg(server.pid, sig)
        except ProcessLookupError:
            return
        try:
            server.wait(wait)
        except subprocess.TimeoutExpired:
            continue
        # The wrapper is gone; make sure its children are too.
        try:
            os.killpg(server.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        return


if __name__ == "__main__":
    main()
