"""Opens a grapple .rrd in Rerun's own web viewer (the `rerun` CLI of rerun-sdk 0.36.3,
`rerun --serve-web FILE.rrd`) in headless Chromium driven by Playwright, saves screenshots
of the Scene and of every tab, and checks that the plots
are there and readable (issue 24):

* the data has arrived: the time panel's clock (read with Tesseract) reaches the
  recording's end (`end_s`), and the picture has then settled (two identical frames);
* every tab click changed the plot area (waited for up to 90 s, then for the picture to
  settle); a tab's checks below are made on up to 3 screenshots 10 s apart and fail when
  the last one fails (a lane the slow viewer is still drawing is not a failure; a lane that
  is missing stays missing);
* every plot panel of a tab holds at least `min_lane_pixels` pixels of its method's lane
  colours, in at least `min_lane_columns` of its pixel columns right of the legend (a
  lane drawn in part holds a share of them);
* the Mass tab passes the same checks on the first frame past a third of the run (at most
  30 s, at least 12 s: every lane's first batch) while the file streams in, except the share of columns: each lane arrives in
  batches of 10 s or 1024 rows, so a panel's lanes can end up to a batch short of the
  clock (on the 20 s `panda-spacecraft`, half the run); there they need only be drawn
  right of the legend;
* the y tick labels of the contact mass error panel (Tesseract) span at most
  `max_error_span` (percentage points).

Usage: python viewer_screenshots.py RERUN_BIN FILE.rrd OUT_DIR [CHROMIUM]
       python viewer_screenshots.py --live RERUN_BIN GRAPPLE_BIN FILE.mcap OUT_DIR [CHROMIUM]
       python viewer_screenshots.py --check OUT_DIR     (the checks on saved screenshots)

`--live`: `rerun --serve-web` starts empty, the page opens on its gRPC server, and
`grapple identify FILE.mcap --rerun connect=rerun+http://127.0.0.1:GRPC/proxy --pace 1`
streams into it at recording speed; once the viewer's clock reads 30 s the Mass tab as it
is open, then every tab (Centroid, Inertia, Inertia error, Residuals, Identifiability, Summary, Telemetry, then Mass) clicked in turn, are checked
(viewer_checks.run_live) as OUT_DIR/live_{tab}.png; grapple's JSON and stderr are
OUT_DIR/live_grapple.json and live_grapple.log.

The expectations come as JSON in GRAPPLE_VIEWER_EXPECT: `end_s`, `methods` (in the
blueprint's order), `colors` (per method, its lanes' RGB colours), `min_lane_pixels`,
`min_lane_columns`, `max_error_span`; without them only the screenshots and the tab changes are checked.
Prints one JSON object: the screenshots written, the console messages at level error, the
requests that failed, whether the viewer settled, what was measured, and `failures` (empty
when every check passed).
CHROMIUM defaults to /usr/bin/chromium (Debian's package); Playwright's own browser
download is never used. WebGL runs on SwiftShader (software), which the viewer warns about.
Requests to hosts other than the local viewer (its analytics, a web font, the examples
manifest) are answered locally with an empty 204, so an offline machine logs no errors.
"""

import base64
import json
import os
import subprocess
import sys
import time
import urllib.request
from urllib.parse import quote, urlparse

import viewer_checks as checks
# The checks are shared with the native viewer's script; hidden_tab_view.py takes
# lane_pixels and pixels from here too.
from viewer_checks import HEIGHT, WIDTH, free_port, lane_pixels, pixels, stop_group  # noqa: F401

# Tab positions in the viewer's tab bar at WIDTH x HEIGHT with grapple's blueprint (side
# panels collapsed): the centre of each tab's title, CSS pixels (the viewer draws on a
# canvas, so there is no element to click). GRAPPLE_TAB_POSITIONS (JSON) overrides them.
TAB_POSITIONS = {"mass": [682, 40], "centroid": [757, 40], "inertia": [834, 40],
                 "inertia_error": [918, 40], "residuals": [1012, 40],
                 "identifiability": [1118, 40], "summary": [1213, 40], "telemetry": [1300, 40]}
# The plot grid of the tabs (right 3/5 of the page, below the tab bar, above the collapsed
# time panel), x0 y0 x1 y1 in pixels; GRAPPLE_PLOT_AREA (JSON) overrides it.
PLOT_AREA = [642, 54, 1600, 972]
# The collapsed time panel's strip at the bottom of the page, where its clock is.
TIME_STRIP = [0, 972, 1600, 1000]


def layout(tab_positions=TAB_POSITIONS):
    return checks.Layout(tab_positions, PLOT_AREA, TIME_STRIP)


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
    return checks.settle(lambda: capture(cdp), first_wait, timeout, every)


def wait_for_end(cdp, end_s, timeout, out, early=None):
    """viewer_checks.wait_for_end on the page's screenshots."""
    return checks.wait_for_end(lambda: capture(cdp), end_s, timeout, out, TIME_STRIP, early)


def check_saved(out, expect):
    """The checks on screenshots already in `out` (no browser)."""
    return checks.check_saved(out, expect, layout())


def browse(page, cdp, out, expect, tab_positions, result):
    """Loads, waits for the data, then shoots and checks the scene and each tab."""
    checks.run(lambda: capture(cdp), page.mouse.click, layout(tab_positions), out, expect, result)


def in_chromium(chromium, url, result, body):
    """Opens `url` in headless Chromium (SwiftShader WebGL, requests to other hosts
    answered locally) and calls `body(page, cdp)` after 20 s; adds the console's errors
    and warnings to `result`."""
    from playwright.sync_api import sync_playwright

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
        time.sleep(20.0)
        body(page, cdp)
        browser.close()
    result["console_errors"] = [t for (k, t) in console if k == "error"]
    result["console_warnings"] = [t for (k, t) in console if k == "warning"]


def serve(rerun, target, body):
    """Starts `rerun --serve-web` (its web viewer and gRPC server on free ports; `target`:
    a file to serve, or none for a live stream) and calls `body(web_port, grpc_port)`;
    stops the server after."""
    web, grpc = free_port(), free_port()
    env = dict(os.environ, CI=os.environ.get("CI", "false"))
    server = subprocess.Popen(
        [rerun, "--serve-web", "--web-viewer-port", str(web), "--port", str(grpc),
         "--hide-welcome-screen", *target],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
        # Its own process group: the pip `rerun` entry point is a wrapper that starts the
        # real viewer binary as a child, which a terminate() of the wrapper leaves running.
        start_new_session=True,
    )
    try:
        if not wait_http(f"http://127.0.0.1:{web}/", 60):
            raise SystemExit("the web viewer did not answer on port %d" % web)
        body(web, grpc)
    finally:
        stop_group(server)


def viewer_url(web, grpc):
    """The web viewer's page, reading the gRPC server's stream."""
    return f"http://127.0.0.1:{web}/?url=" + quote(f"rerun+http://127.0.0.1:{grpc}/proxy", safe="")


def live(rerun, grapple, recording, out, chromium, expect, tab_positions, result):
    """The live check: an empty `rerun --serve-web`, `grapple identify RECORDING --rerun
    connect=...:GRPC/proxy --pace 1` streaming into its gRPC server once the page has
    opened, the tabs checked 30 s into the stream (viewer_checks.run_live)."""
    def body(web, grpc):
        def watch(page, cdp):
            url = f"rerun+http://127.0.0.1:{grpc}/proxy"
            stream, started = checks.start_stream(grapple, recording, url, out)
            try:
                checks.run_live(lambda: capture(cdp), page.mouse.click, layout(tab_positions),
                                out, expect, result, stream, started)
            finally:
                stop_group(stream)

        in_chromium(chromium, viewer_url(web, grpc), result, watch)

    serve(rerun, [], body)


def main():
    expect = json.loads(os.environ.get("GRAPPLE_VIEWER_EXPECT", "{}"))
    global PLOT_AREA
    PLOT_AREA = json.loads(os.environ.get("GRAPPLE_PLOT_AREA", json.dumps(PLOT_AREA)))
    if sys.argv[1] == "--check":
        json.dump(check_saved(sys.argv[2], expect), sys.stdout, indent=1)
        return
    tab_positions = dict(TAB_POSITIONS, **json.loads(os.environ.get("GRAPPLE_TAB_POSITIONS", "{}")))
    result = {"screenshots": {}, "console_errors": [], "failed_requests": [], "settled": {},
              "tabs": {}, "failures": []}
    if sys.argv[1] == "--live":
        rerun, grapple, recording, out = sys.argv[2:6]
        chromium = sys.argv[6] if len(sys.argv) > 6 else "/usr/bin/chromium"
        os.makedirs(out, exist_ok=True)
        live(rerun, grapple, recording, out, chromium, expect, tab_positions, result)
    else:
        rerun, rrd, out = sys.argv[1], sys.argv[2], sys.argv[3]
        chromium = sys.argv[4] if len(sys.argv) > 4 else "/usr/bin/chromium"
        os.makedirs(out, exist_ok=True)
        serve(rerun, [rrd], lambda web, grpc: in_chromium(
            chromium, viewer_url(web, grpc), result,
            lambda page, cdp: browse(page, cdp, out, expect, tab_positions, result)))
    json.dump(result, sys.stdout, indent=1)


if __name__ == "__main__":
    main()
