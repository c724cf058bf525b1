"""Opens a grapple .rrd in Rerun's own web viewer (the `rerun` CLI of rerun-sdk 0.36.3,
`rerun --serve-web FILE.rrd`) in headless Chromium driven by Playwright, saves screenshots
of the Scene and of the Mass, Inertia error and Residuals tabs, and checks that the plots
are there and readable (issue 24):

* the data has arrived: the time panel's clock (read with Tesseract) reaches the
  recording's end (`end_s`), and the picture has then settled (two identical frames);
* every tab click changed the plot area (the script waits up to 90 s for the change, then
  for the picture to settle);
* a tab's checks below are made on up to `ATTEMPTS` screenshots 10 s apart and fail only
  when the last one fails (a lane the slow viewer is still drawing is not a failure; a
  lane that is missing stays missing);
* every plot panel of a tab holds at least `min_lane_pixels` pixels of its method's lane
  colours, in at least `min_lane_columns` of its pixel columns right of the legend (a
  lane drawn in part holds a share of them);
* the Mass tab passes the same checks on the first frame past a third of the run (at most
  30 s) while the file streams in, except the share of columns: each lane arrives in
  batches of 10 s or 1024 rows, so while the file streams in a panel's lanes can end up to
  a batch short of the clock (on the 20 s `panda-spacecraft`, half the run); there a
  panel's lanes need only be drawn right of its legend;
* the y tick labels of the contact mass error panel (Tesseract) span at most
  `max_error_span` (percentage points).

Usage: python viewer_screenshots.py RERUN_BIN FILE.rrd OUT_DIR [CHROMIUM]
       python viewer_screenshots.py --check OUT_DIR     (the checks on saved screenshots)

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
import hashlib
import json
import os
import re
import socket
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from urllib.parse import quote, urlparse

import numpy as np
from PIL import Image

WIDTH, HEIGHT = 1600, 1000
# Tab positions in the viewer's tab bar at WIDTH x HEIGHT with grapple's blueprint (side
# panels collapsed): the centre of each tab's title, CSS pixels (the viewer draws on a
# canvas, so there is no element to click). GRAPPLE_TAB_POSITIONS (JSON) overrides them.
TAB_POSITIONS = {"mass": [682, 40], "inertia_error": [918, 40], "residuals": [1012, 40]}
# The plot grid of the tabs (right 3/5 of the page, below the tab bar, above the collapsed
# time panel), x0 y0 x1 y1 in pixels; GRAPPLE_PLOT_AREA (JSON) overrides it.
PLOT_AREA = [642, 54, 1600, 972]
# Width of a plot's legend (bottom left, opaque: it hides the lanes behind it), px.
LEGEND_W = 200
# The collapsed time panel's strip at the bottom of the page, where its clock is.
TIME_STRIP = [0, 972, 1600, 1000]
# Screenshots of a tab checked before it fails, 10 s apart: the software-rendered viewer
# on a loaded machine may still be drawing a lane; a lane that is missing stays missing.
ATTEMPTS = 3
# Per tab, in the order they are clicked (Mass, the tab open at the start, last, so that
# its click changes the view too): views per method and grid columns, as
# viz/src/blueprint.rs lays them out.
TABS = {
    "inertia_error": {"per_method": 6, "rows_of": ["errors"], "columns": 3},
    "residuals": {"per_method": 2, "rows_of": ["residuals"], "columns": 2},
    "mass": {"per_method": 1, "rows_of": ["estimates", "errors"], "columns": None},
}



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


def pixels(png):
    """The RGB pixels of a PNG (bytes or path) as an int array, rows by columns."""
    if isinstance(png, bytes):
        import io
        png = io.BytesIO(png)
    return np.asarray(Image.open(png).convert("RGB"), dtype=np.int16)


def ocr(img, psm=6, whitelist=None):
    """Tesseract's text of a crop (upscaled 4x; inverted first when dark, so that the text
    is dark on light in either of the viewer's themes)."""
    g = Image.fromarray(img.astype(np.uint8)).convert("L")
    g = g.resize((g.width * 4, g.height * 4), Image.LANCZOS)
    if np.median(np.asarray(g)) < 128:
        g = Image.eval(g, lambda v: 255 - v)
    with tempfile.NamedTemporaryFile(suffix=".png") as f:
        g.save(f.name)
        args = ["tesseract", f.name, "stdout", "--psm", str(psm)]
        if whitelist:
            args += ["-c", f"tessedit_char_whitelist={whitelist}"]
        out = subprocess.run(args, capture_output=True, text=True)
    return out.stdout


def clock_seconds(text):
    """Times in the viewer's duration format (`+1m 40.000s`, `+99.95s`, `1h 2m 3s`), s."""
    found = []
    pat = r"\+?(?:(\d+)\s?h\s?)?(?:(\d+)\s?m(?!s)\s?)?(\d+(?:[.,]\d+)?)\s?s\b"
    for h, m, sec in re.findall(pat, text):
        found.append(int(h or 0) * 3600 + int(m or 0) * 60 + float(sec.replace(",", ".")))
    return found


def wait_for_end(cdp, end_s, timeout, out, early=None):
    """Waits until the time panel's clock reaches `end_s` - 0.5 s (the viewer has the whole
    recording); returns (reached, latest clock seen, its text). The first frame whose clock
    has passed a third of the run (at most 30 s) goes to `early(img, clock)` (the Mass tab
    while the file streams in)."""
    deadline = time.time() + timeout
    best, text = None, ""
    while time.time() < deadline:
        img = pixels(capture(cdp))
        x0, y0, x1, y1 = TIME_STRIP
        text = ocr(img[y0:y1, x0:x1], psm=11)
        times = clock_seconds(text)
        if times:
            best = max(times)
            if early and best >= min(30.0, end_s / 3):
                early(img, best)
                early = None
            if best >= end_s - 0.5:
                return True, best, text
        time.sleep(5.0)
    Image.fromarray(img.astype(np.uint8)).save(os.path.join(out, "not_loaded.png"))
    return False, best, text


def cells(key, methods):
    """The plot panels of tab `key`: (method, row kind, x0, y0, x1, y1)."""
    spec = TABS[key]
    per = spec["per_method"]
    views = [(kind, m) for kind in spec["rows_of"] for m in methods for _ in range(per)]
    columns = spec["columns"] or len(methods)
    rows = (len(views) + columns - 1) // columns
    x0, y0, x1, y1 = PLOT_AREA
    w, h = (x1 - x0) / columns, (y1 - y0) / rows
    out = []
    for i, (kind, m) in enumerate(views):
        r, c = divmod(i, columns)
        out.append((m, kind, int(x0 + c * w), int(y0 + r * h), int(x0 + (c + 1) * w), int(y0 + (r + 1) * h)))
    return out


def near(img, colors, tol=40):
    """The pixels of `img` within `tol` (per channel) of one of `colors`, as a mask."""
    mask = np.zeros(img.shape[:2], dtype=bool)
    for c in colors:
        mask |= (np.abs(img - np.array(c, dtype=np.int16)) <= tol).all(axis=2)
    return mask


def lane_pixels(img, cell, colors):
    """Lane-colour pixels in a panel below its title bar, and the fraction of its columns
    right of the legend ([`LEGEND_W`]) holding one: a lane drawn over the whole run holds
    most of them, a lane drawn in part (issue 24, item 3) a share, only the legend's dots
    none."""
    _, _, x0, y0, x1, y1 = cell
    mask = near(img[y0 + 26:y1 - 4, x0 + 4:x1 - 4], colors)
    return int(mask.sum()), float(mask[:, LEGEND_W:].any(axis=0).mean())


def tick_span(img, cell, out, name):
    """The y tick labels at a panel's left edge (Tesseract, one label line at a time):
    (span, numbers, text). The labels are grey; the coloured pixels of lanes drawn over
    them are painted over with the background first."""
    _, _, x0, y0, x1, y1 = cell
    crop = img[y0 + 26:y1 - 22, x0 + 2:x0 + 62].copy()
    coloured = (crop.max(axis=2) - crop.min(axis=2)) > 40
    crop[coloured] = np.median(crop.reshape(-1, 3), axis=0)
    Image.fromarray(crop.astype(np.uint8)).save(os.path.join(out, f"{name}_yticks.png"))
    gray = crop.mean(axis=2)
    ink = gray < 200 if np.median(gray) >= 128 else gray > 55
    ink[:, ink.mean(axis=0) > 0.3] = False  # vertical lines: the axis, lanes' remnants
    rows = ink.sum(axis=1) > 1
    nums, texts, r = [], [], 0
    while r < len(rows):
        if not rows[r]:
            r += 1
            continue
        end = r
        while end < len(rows) and rows[end]:
            end += 1
        if end - r >= 5:
            line = crop[max(r - 3, 0):end + 3]
            t = ocr(line, psm=7, whitelist="0123456789.-").replace(" ", "").strip().rstrip(".-")
            texts.append(t)
            m = re.fullmatch(r"-?\d+(?:\.\d+)?", t)
            if m:
                nums.append(float(t))
        r = end
    run = tick_run(nums)
    span = max(run) - min(run) if len(run) >= 2 else None
    return span, nums, " | ".join(texts)


def tick_run(nums):
    """The longest run of `nums` (tick labels top to bottom) whose steps are 1 to 3 times
    the median step (a label not read leaves a double step): a label Tesseract misread
    (`-9.03` for `-0.03`) breaks the run instead of widening the span."""
    if len(nums) < 3:
        return nums
    steps = [b - a for a, b in zip(nums, nums[1:])]
    step = sorted(steps)[len(steps) // 2]
    best, cur = [nums[0]], [nums[0]]
    for a, b in zip(nums, nums[1:]):
        k = (b - a) / step if step else 0.0
        if 0.75 <= k <= 3.25 and abs(k - round(k)) <= 0.25:
            cur.append(b)
        else:
            cur = [b]
        if len(cur) > len(best):
            best = list(cur)
    return best


def check_tab(key, img, before, expect, out, failures):
    """The checks of one tab's screenshot: changed (when `before` is given), lanes per
    panel, error ticks."""
    x0, y0, x1, y1 = PLOT_AREA
    res = {}
    if before is not None:
        a, b = img[y0:y1, x0:x1], before[y0:y1, x0:x1]
        res["changed_fraction"] = float((np.abs(a - b).max(axis=2) > 8).mean())
        if res["changed_fraction"] < 0.02:
            failures.append(f"{key}: the click did not change the view ({res['changed_fraction']:.4f})")
    methods = expect.get("methods")
    if not methods:
        return res
    threshold = expect.get("min_lane_pixels", 400)
    cover = expect.get("min_lane_columns", 0.6)
    if "@early" in key:
        cover = 1e-9  # some column right of the legend (module docs: lanes arrive in batches)
    res["panels"] = []
    for cell in cells(key.split("@")[0], methods):
        n, f = lane_pixels(img, cell, expect["colors"][cell[0]])
        res["panels"].append({"method": cell[0], "kind": cell[1], "rect": cell[2:],
                              "lane_pixels": n, "lane_columns": round(f, 3)})
        if n < threshold or f < cover:
            failures.append(f"{key}: panel {cell[0]} {cell[1]} at {cell[2:]} has {n} lane pixels "
                            f"in {f:.0%} of its columns (< {threshold} or < {cover:.0%})")
    if key.startswith("mass") and "contact" in methods:
        cell = next(c for c in cells("mass", methods) if c[0] == "contact" and c[1] == "errors")
        name = key.replace("@", "_") + "_contact_error"
        span, nums, text = tick_span(img, cell, out, name)
        res["contact_error_ticks"] = {"span": span, "numbers": nums, "text": text}
        limit = expect.get("max_error_span", 2.0)
        if span is None or span > limit:
            failures.append(f"{key}: contact error ticks {nums} span {span} (> {limit} or unreadable)")
    return res


def check_saved(out, expect):
    """The checks on screenshots already in `out` (no browser)."""
    failures, tabs = [], {}
    for key in [*TABS, "mass@early"]:
        path = os.path.join(out, key.replace("@", "_") + ".png")
        if os.path.exists(path):
            before = os.path.join(out, f"{key}_before.png")
            b = pixels(before) if os.path.exists(before) and "@" not in key else None
            tabs[key] = check_tab(key, pixels(path), b, expect, out, failures)
    return {"tabs": tabs, "failures": failures}


def browse(page, cdp, out, expect, tab_positions, result):
    """Loads, waits for the data, then shoots and checks the scene and each tab."""
    failures = result["failures"]
    timeout = float(os.environ.get("GRAPPLE_VIEWER_TIMEOUT", "900"))
    if "end_s" in expect:
        def early(img, clock):
            name = "mass@early"
            Image.fromarray(img.astype(np.uint8)).save(os.path.join(out, "mass_early.png"))
            result["screenshots"][name] = os.path.join(out, "mass_early.png")
            result["tabs"][name] = dict(check_tab(name, img, None, expect, out, failures), clock_s=clock)

        ok, seen, text = wait_for_end(cdp, expect["end_s"], timeout, out, early)
        result["loaded"] = {"reached_end": ok, "clock_s": seen, "text": text.strip()}
        if not ok:
            failures.append(f"the time panel never reached {expect['end_s']} s (last read: {seen})")
    result["settled"]["scene"] = settle(cdp, 5.0, 120.0)
    path = os.path.join(out, "scene.png")
    before = pixels(capture(cdp, path))
    result["screenshots"]["scene"] = path
    for key in TABS:
        if key not in tab_positions:
            continue
        x, y = tab_positions[key]
        page.mouse.click(x, y)
        result["waited_for_change_s"][key] = wait_for_change(cdp, before, 90.0)
        result["settled"][key] = settle(cdp, 2.0, 120.0)
        path = os.path.join(out, f"{key}.png")
        Image.fromarray(before.astype(np.uint8)).save(os.path.join(out, f"{key}_before.png"))
        result["screenshots"][key] = path
        for attempt in range(1, ATTEMPTS + 1):
            img = pixels(capture(cdp, path))
            found = []
            result["tabs"][key] = dict(check_tab(key, img, before, expect, out, found), attempts=attempt)
            if not found:
                break
            time.sleep(10.0)
        failures.extend(found)
        before = img


def wait_for_change(cdp, before, timeout):
    """Seconds until the plot area differs from `before` (a tab click taken), or None after
    `timeout`. Under load the software-rendered viewer can take a while to draw the new
    tab; a check made before it has would fail on the old view."""
    start = time.time()
    x0, y0, x1, y1 = PLOT_AREA
    while time.time() - start < timeout:
        img = pixels(capture(cdp))
        if (np.abs(img[y0:y1, x0:x1] - before[y0:y1, x0:x1]).max(axis=2) > 8).mean() >= 0.02:
            return round(time.time() - start, 1)
        time.sleep(1.0)
    return None


def main():
    expect = json.loads(os.environ.get("GRAPPLE_VIEWER_EXPECT", "{}"))
    global PLOT_AREA
    PLOT_AREA = json.loads(os.environ.get("GRAPPLE_PLOT_AREA", json.dumps(PLOT_AREA)))
    if sys.argv[1] == "--check":
        json.dump(check_saved(sys.argv[2], expect), sys.stdout, indent=1)
        return
    from playwright.sync_api import sync_playwright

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
    result = {"screenshots": {}, "console_errors": [], "failed_requests": [], "settled": {},
              "waited_for_change_s": {}, "tabs": {}, "failures": []}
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
            time.sleep(20.0)
            browse(page, cdp, out, expect, tab_positions, result)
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
