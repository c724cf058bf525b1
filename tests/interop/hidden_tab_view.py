"""Opens a hidden_tab_repro.py .rrd in the web viewer (headless Chromium, as
viewer_screenshots.py does), waits for the clock to reach the end, clicks the Bravo tab
(found by Tesseract) and prints the share of each Bravo panel's columns right of the
legend that hold a lane colour. Usage: python hidden_tab_view.py FILE.rrd OUT_DIR"""
import json, os, subprocess, sys, time
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import viewer_screenshots as v
import numpy as np
from PIL import Image
from urllib.parse import quote
from playwright.sync_api import sync_playwright

rrd, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)
web, grpc = v.free_port(), v.free_port()
server = subprocess.Popen(["/work/venv/bin/rerun", "--serve-web", "--web-viewer-port", str(web), "--port", str(grpc), "--hide-welcome-screen", rrd],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ, CI="false"), start_new_session=True)
res = {}
try:
    v.wait_http(f"http://127.0.0.1:{web}/", 60)
    url = f"http://127.0.0.1:{web}/?url=" + quote(f"rerun+http://127.0.0.1:{grpc}/proxy", safe="")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--no-sandbox"])
        page = b.new_page(viewport={"width": 1600, "height": 1000})
        page.route("**/*", lambda r: r.continue_() if "127.0.0.1" in r.request.url else r.fulfill(status=204, body=""))
        cdp = page.context.new_cdp_session(page)
        page.goto(url)
        time.sleep(10)
        res["loaded"] = v.wait_for_end(cdp, 99.95, 600, out)[:2]
        v.settle(cdp, 2, 60)
        img = v.pixels(v.capture(cdp, os.path.join(out, "alpha.png")))
        g = Image.fromarray(img[:80].astype(np.uint8)).convert("L").resize((6400, 320))
        g.save("/tmp/i24/tabs.png")
        tsv = subprocess.run(["tesseract", "/tmp/i24/tabs.png", "stdout", "--psm", "11", "tsv"], capture_output=True, text=True).stdout
        pos = None
        for line in tsv.splitlines()[1:]:
            f = line.split("\t")
            if len(f) == 12 and "Bravo" in f[11]:
                pos = ((int(f[6]) + int(f[8]) / 2) / 4, (int(f[7]) + int(f[9]) / 2) / 4)
        res["bravo_at"] = pos
        page.mouse.click(*pos)
        v.settle(cdp, 2, 60)
        img = v.pixels(v.capture(cdp, os.path.join(out, "bravo.png")))
        cols = []
        colors = [[70, 140, 255], [190, 110, 255], [0, 215, 230]]
        h0 = int(pos[1]) + 20
        for r in range(2):
            for c in range(2):
                x0, x1 = c * 800, (c + 1) * 800
                y0 = h0 + r * (970 - h0) // 2
                y1 = h0 + (r + 1) * (970 - h0) // 2
                cols.append(round(v.lane_pixels(img, (0, 0, x0, y0, x1, y1), colors)[1], 3))
        res["bravo_lane_columns"] = cols
        b.close()
finally:
    v.stop_group(server)
print(json.dumps(res))
