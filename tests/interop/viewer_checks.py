"""The checks of a grapple .rrd's screenshots in a Rerun viewer (issue 24), shared by the web
viewer's script (viewer_screenshots.py, headless Chromium) and the native viewer's
(native_viewer_screenshots.py, Xvfb): what a viewer must show is the same in both, only
where it draws it (a `Layout`) and how a screenshot is taken and a tab clicked differ.

* `run(shoot, click, layout, out, expect, result)` waits until the time panel's clock
  (Tesseract) reaches the recording's end (`end_s`), checking the Mass tab on the first
  frame past a third of the run and past 12 s (its lanes drawn right of their legends; the share of
  columns is not asked while lanes still arrive in batches), waits for the picture to
  settle, then clicks each tab, waits (up to 90 s) for the plot area to change, and checks
  its screenshot (`check_tab`): the click changed the plot area, every plot panel holds
  its lanes' colours, the contact mass error panel's y ticks span at most
  `max_error_span`. A tab's checks are made on up to `ATTEMPTS` screenshots 10 s apart and
  fail when the last one fails.
* `check_saved(out, expect, layout)` runs the same tab checks on saved screenshots.
* `run_live(shoot, click, layout, out, expect, result, stream, started)` checks a live
  stream (`grapple identify --rerun connect=URL --pace 1`, started by `start_stream`)
  once the viewer's clock reads `LIVE_AT_S` s: the Mass tab as it is open, then each tab
  clicked (the screenshot shows it: its first panel's title, read by Tesseract), every
  plot panel holds its lanes (over at least
  `min_lane_columns_live` of its columns: a lane arrives in batches of 10 s of recording
  time), and the contact error panels' y ticks lie within `error_bounds` of 0 % (Mass
  ±1 %, Inertia error ±3 %). Screenshots `live_{tab}.png`.

`shoot()` returns a PNG (bytes) of the viewer at WIDTH x HEIGHT, `click(x, y)` clicks there.
"""

import hashlib
import io
import os
import re
import signal
import socket
import subprocess
import tempfile
import time

import numpy as np
from PIL import Image, ImageOps

WIDTH, HEIGHT = 1600, 1000
# Width of a plot's legend (bottom left, opaque: it hides the lanes behind it), px. The
# same egui widget at one pixel per point in both viewers.
LEGEND_W = 200
# Screenshots of a tab checked before it fails, 10 s apart: a software-rendered viewer on
# a loaded machine may still be drawing a lane; a lane that is missing stays missing.
ATTEMPTS = 3
# Per tab, in the order they are clicked (Mass, the tab open at the start, last, so that
# its click changes the view too), as viz/src/blueprint.rs lays them out: the plot panels,
# either per method (`per_method` views of each kind of `rows_of`, methods in turn) or
# `fixed` (a kind per panel), in a grid of `columns` (None: one per method); what the
# title of the first panel holds (spaces left out; None for a tab that is one view, the
# Summary, whose tab is its title); `text`, what the view must show below its title (the
# Summary tab's document, which has no plot; it also tells that the tab is shown). A panel's kind names
# its lanes' colours (`panel_colors`).
TABS = {
    "centroid": {"per_method": 3, "rows_of": ["estimates", "errors"], "columns": 3, "title": "ax(m)"},
    "inertia": {"per_method": 6, "rows_of": ["estimates"], "columns": 3, "title": "Ixx(kgm2)"},
    "inertia_error": {"per_method": 6, "rows_of": ["errors"], "columns": 3, "title": "Ixxerror"},
    "residuals": {"per_method": 2, "rows_of": ["residuals"], "columns": 2, "title": "residual"},
    "identifiability": {"fixed": ["condition", "physical"], "columns": 1, "title": "condition"},
    "summary": {"fixed": [], "columns": 1, "title": None, "text": "Identificationreport"},
    "telemetry": {"fixed": ["xyz", "xyz", "joints", "joints", "xyz", "xyz", "xyz", "xyz"],
                  "columns": 2, "title": "baseangularvelocity"},
    "mass": {"per_method": 1, "rows_of": ["estimates", "errors"], "columns": None, "title": "m(kg)"},
}
# Panel kinds whose lanes are each checked for pixels of their own colour: on the
# physical verdict's panel every lane is a 0 or 1 line, and lanes at the same level of
# the same width (a method's `ls`, the other's `ls`) hide each other wholly; the joints'
# lanes are shades of one blue closer together than the colour tolerance.
EACH_LANE_KINDS = {"estimates", "errors", "residuals", "condition", "xyz"}


# The top of the Scene view's 3D area below its title bar in both viewers, px (the plot
# grid's top on the right, `PLOT_AREA`).
SCENE_TOP = 53


class Layout:
    """Where a viewer draws what is checked, in pixels of a WIDTH x HEIGHT screenshot:
    `tabs`, the centre of each tab's title in the tab bar (key of TABS -> [x, y]);
    `plot_area`, the plot grid of the tabs (x0 y0 x1 y1); `time_strip`, the collapsed time
    panel's strip, where its clock is (x0 y0 x1 y1); `scene`, the top left corner of the
    Scene view's 3D area ([x, y]; viz/src/labels.rs places labels in its pixels)."""

    def __init__(self, tabs, plot_area, time_strip, scene=(0, SCENE_TOP)):
        self.tabs, self.plot_area, self.time_strip = dict(tabs), list(plot_area), list(time_strip)
        self.scene = list(scene)



# Recording seconds into a live stream paced at recording speed (the viewer's clock) at
# which its tabs are checked (issue 24: "at 30 s into a live `--rerun spawn`-like
# stream"); on 2 cores the clock reads it some 5 s after grapple started.
LIVE_AT_S = 30.0


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def settle(shoot, first_wait, timeout, every=4.0):
    """Waits until two screenshots `every` s apart are identical; True if they were."""
    time.sleep(first_wait)
    end = time.time() + timeout
    last = hashlib.sha256(shoot()).digest()
    while time.time() < end:
        time.sleep(every)
        h = hashlib.sha256(shoot()).digest()
        if h == last:
            return True
        last = h
    return False


def pixels(png):
    """The RGB pixels of a PNG (bytes or path) as an int array, rows by columns."""
    if isinstance(png, bytes):
        png = io.BytesIO(png)
    return np.asarray(Image.open(png).convert("RGB"), dtype=np.int16)


def ocr(img, psm=6, whitelist=None):
    """Tesseract's text of a crop (upscaled 4x; when dark, contrast stretched, for the
    faded labels of minor ticks, and inverted, so that the text is dark on light in either
    of the viewer's themes; a light crop is read as it is: stretched, a lone `0` label
    went unread)."""
    g = Image.fromarray(img.astype(np.uint8)).convert("L")
    if np.median(np.asarray(g)) < 128:
        g = Image.eval(ImageOps.autocontrast(g), lambda v: 255 - v)
    g = g.resize((g.width * 4, g.height * 4), Image.LANCZOS)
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


# The lanes reach the viewer in batches of 10 s of recording time (or 1024 rows): before
# the clock passes the first batch and a margin, a method's panels can be empty however
# readable the viewer is (docs/design.md section 7).
FIRST_BATCH_S = 12.0


def early_clock(end_s):
    """The clock (s) past which a frame is the early one: a third of the run (at most 30 s),
    and never before every lane's first batch can have arrived ([`FIRST_BATCH_S`])."""
    return max(min(30.0, end_s / 3), FIRST_BATCH_S)


def wait_for_end(shoot, end_s, timeout, out, time_strip, early=None, every=5.0):
    """Waits until the time panel's clock (in `time_strip`) reaches `end_s` - 0.5 s (the
    viewer has the whole recording); returns (reached, latest clock seen, its text). The
    first frame whose clock has passed [`early_clock`] goes to `early(img, clock)` (the
    Mass tab while the file streams in). Reads every `every` s."""
    deadline = time.time() + timeout
    best, text = None, ""
    while time.time() < deadline:
        img = pixels(shoot())
        x0, y0, x1, y1 = time_strip
        text = ocr(img[y0:y1, x0:x1], psm=11)
        times = clock_seconds(text)
        if times:
            best = max(times)
            if early and best >= early_clock(end_s):
                early(img, best)
                early = None
            if best >= end_s - 0.5:
                return True, best, text
        time.sleep(every)
    Image.fromarray(img.astype(np.uint8)).save(os.path.join(out, "not_loaded.png"))
    return False, best, text


def cells(key, methods, plot_area):
    """The plot panels of tab `key` in `plot_area`: (method or None, kind, x0, y0, x1, y1)."""
    spec = TABS[key]
    if "fixed" in spec:
        views = [(kind, None) for kind in spec["fixed"]]
    else:
        per = spec["per_method"]
        views = [(kind, m) for kind in spec["rows_of"] for m in methods for _ in range(per)]
    columns = spec["columns"] or len(methods)
    rows = max((len(views) + columns - 1) // columns, 1)
    x0, y0, x1, y1 = plot_area
    w, h = (x1 - x0) / columns, (y1 - y0) / rows
    out = []
    for i, (kind, m) in enumerate(views):
        r, c = divmod(i, columns)
        out.append((m, kind, int(x0 + c * w), int(y0 + r * h), int(x0 + (c + 1) * w), int(y0 + (r + 1) * h)))
    return out


def panel_colors(cell, expect):
    """The colours of the lanes a panel draws, by its kind: a method's lanes (`colors`;
    `residual_colors` on residual panels), each method's colour on the condition panel
    (`method_colors`), every lane on the physical verdict's, and the Telemetry tab's x, y,
    z colours (`xyz_colors`) or joint colours (`joints_colors`)."""
    method, kind = cell[0], cell[1]
    if kind in ("estimates", "errors"):
        return expect["colors"][method]
    if kind == "residuals":
        return expect["residual_colors"][method]
    if kind == "condition":
        return [expect["method_colors"][m] for m in expect["methods"]]
    if kind == "physical":
        return [c for m in expect["methods"] for c in expect["colors"][m]]
    return expect[f"{kind}_colors"]


def near(img, colors, tol=40):
    """The pixels of `img` within `tol` (per channel) of one of `colors`, as a mask."""
    mask = np.zeros(img.shape[:2], dtype=bool)
    for c in colors:
        mask |= (np.abs(img - np.array(c, dtype=np.int16)) <= tol).all(axis=2)
    return mask


def lane_pixels(img, cell, colors, right_of_legend=False):
    """Lane-colour pixels in a panel below its title bar (only right of the legend, where
    its dots are not, with `right_of_legend`), and the fraction of its columns right of
    the legend ([`LEGEND_W`]) holding one: a lane drawn over the whole run holds most of
    them, a lane drawn in part (issue 24, item 3) a share, only the legend's dots none."""
    _, _, x0, y0, x1, y1 = cell
    mask = near(img[y0 + 26:y1 - 4, x0 + 4:x1 - 4], colors)
    right = mask[:, LEGEND_W:]
    return int((right if right_of_legend else mask).sum()), float(right.any(axis=0).mean())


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
    # Dark theme: the labels of minor ticks are faded to grey 53 on 13, the grid lines 33;
    # light theme: to grey 214 on 255, the grid lines 235 to 250.
    light = np.median(gray) >= 128
    ink = gray < 228 if light else gray > 45
    ink[:, ink.mean(axis=0) > 0.3] = False  # vertical lines: the axis, lanes' remnants
    # A faded `1` in the light theme is one pixel wide.
    rows = ink.sum(axis=1) > (0 if light else 1)
    nums, texts, r = [], [], 0
    while r < len(rows):
        if not rows[r]:
            r += 1
            continue
        end = r
        while end < len(rows) and rows[end]:
            end += 1
        # Light theme (the web viewer, whose faded labels are read since issue 24's live
        # check): a label cut by the crop's bottom edge (the time axis' strip) is misread
        # (`-1` as `4`) and skipped, and a legend beside a label is blanked.
        if end - r >= 5 and not (light and end == len(rows)):
            line = crop[max(r - 3, 0):end + 3]
            if light:
                line = label_only(line, ink[max(r - 3, 0):end + 3])
                if line.min() > 200:
                    # A faded label: stretched to black on white (a whole light crop
                    # stretched loses a lone dark `0`, see `ocr`; one faded line does not).
                    lo = float(line.min())
                    line = (line.astype(float) - lo) * (255.0 / max(255.0 - lo, 1.0))
            t = ocr(line, psm=7, whitelist="0123456789.-").replace(" ", "").strip().rstrip(".-")
            # The viewer writes no leading zero: `04` is a `0` with the dark remnants of
            # lanes past the axis read as a digit (native viewer, paper-7dof Ixz).
            t = re.sub(r"^(-?)0\d+$", "0", t)
            texts.append(t)
            m = re.fullmatch(r"-?\d+(?:\.\d+)?", t)
            if m:
                nums.append(float(t))
        r = end
    run = tick_run(nums)
    span = max(run) - min(run) if len(run) >= 2 else None
    return span, nums, " | ".join(texts)


def label_only(line, ink, gap=6):
    """`line` (a tick label's rows of the crop, `ink` its inked pixels) with everything
    right of the label blanked to the background: the label ends at the first `gap`
    empty columns after its first inked one, and a legend drawn over the plot beside it
    was read as part of it (`truth` as `7`). The width is kept (a lone `0` in a crop cut
    to its width goes unread)."""
    used = ink.any(axis=0)
    start = int(np.argmax(used)) if used.any() else 0
    empty = 0
    for c in range(start, len(used)):
        empty = 0 if used[c] else empty + 1
        if empty >= gap:
            line = line.copy()
            line[:, c - gap + 1:] = np.median(line.reshape(-1, 3), axis=0)
            break
    return line


def tick_run(nums):
    """The longest run of `nums` (tick labels top to bottom) whose steps are 1 to 3 times
    the median step (a label not read leaves a double step): a label Tesseract misread
    (`-9.03` for `-0.03`) breaks the run instead of widening the span. Labels fall from top
    to bottom, so the median is of the falling steps (with `1, 0, 2`, a misread `-1` last,
    the median of all steps was the rise)."""
    if len(nums) < 3:
        return nums
    steps = [b - a for a, b in zip(nums, nums[1:])]
    falls = sorted(d for d in steps if d < 0)
    if not falls:
        return nums[:1]
    step = falls[len(falls) // 2]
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


def check_tab(key, img, before, expect, out, failures, plot_area, min_change=0.02):
    """The checks of one tab's screenshot: changed by at least `min_change` of the plot
    area (when `before` is given), lanes per panel, error ticks. `key` is the tab's (a key
    of TABS), with `@early` (the file still streaming in) or `@live...` (a live stream)
    after it for the laxer share of columns."""
    res = {}
    if before is not None:
        res["changed_fraction"] = changed_fraction(img, before, plot_area)
        if res["changed_fraction"] < min_change:
            failures.append(f"{key}: the click did not change the view "
                            f"({res['changed_fraction']:.4f} < {min_change:.4f})")
    methods = expect.get("methods")
    if not methods:
        return res
    text = TABS[key.split("@")[0]].get("text")
    if text:
        res["text"] = check_text(key, img, text, failures, plot_area)
    res["panels"] = check_lanes(key, img, expect, failures, plot_area)
    ticks = check_error_ticks(key, img, expect, out, failures, plot_area)
    if ticks:
        res["contact_error_ticks"] = ticks
    return res


def check_text(key, img, text, failures, plot_area):
    """Tesseract's text of the top of a tab's view below its title bar (a document view's
    first lines); a failure unless it holds `text` (spaces left out). Returns what was
    read."""
    x0, y0, x1, _ = plot_area
    read = ocr(img[y0 + 26:y0 + 200, x0:x1], psm=6)
    if text not in read.replace(" ", "").replace("\n", ""):
        failures.append(f"{key}: the view does not show {text!r} (read: {read.strip()[:200]!r})")
    return read.strip()[:200]


def ocr_label(crop, color=None, tol=45, scale=6):
    """Tesseract's text of one scene label's crop: the pixels within `tol` (per channel)
    of the text's colour `color` (the label's entity colour; without one, those more than
    60 from the crop's median, the label's background) made black on white, upscaled
    `scale` times, with a white margin. Through `ocr`'s grey stretch the small coloured text on a
    translucent box read `momentum rls` as `hamanisn ris`, and by distance from the
    background alone the scene's lines behind a label (an inertia ellipsoid's, the arm's)
    were read with it."""
    a = crop.astype(float)
    if color is None:
        ink = np.abs(a - np.median(a.reshape(-1, 3), axis=0)).max(axis=2) > 60
    else:
        ink = np.abs(a - np.array(color, dtype=float)).max(axis=2) <= tol
    g = Image.fromarray(np.where(ink, 0, 255).astype(np.uint8))
    g = g.resize((g.width * scale, g.height * scale), Image.BICUBIC)
    g = ImageOps.expand(g, border=20, fill=255)
    with tempfile.NamedTemporaryFile(suffix=".png") as f:
        g.save(f.name)
        args = ["tesseract", f.name, "stdout", "--psm", "7", "--dpi", "300"]
        return subprocess.run(args, capture_output=True, text=True).stdout.strip()


def check_scene_labels(img, expect, out, failures, scene):
    """Each label of `scene_labels` (text, background rect in Scene view pixels, from
    viz/src/labels.rs, and its text's colour) read by Tesseract in its own crop of the screenshot (its rect,
    offset by the Scene view's corner `scene`): the text read, spaces and commas left out,
    must hold the expected one's at least 70 % (the share of the expected text's characters
    matched). A label drawn over another, or elsewhere than the viewer's rule puts it,
    is not read so. Crops `scene_label{i}.png`. Returns per label what was read."""
    import difflib
    read = []
    norm = lambda t: re.sub(r"[\s,.]", "", t).lower()
    for i, lab in enumerate(expect.get("scene_labels", [])):
        x0, y0, x1, y1 = lab["rect"]
        ox, oy = scene
        box = [int(max(x0 + ox - 3, 0)), int(max(y0 + oy - 2, 0)), int(x1 + ox + 3), int(y1 + oy + 2)]
        crop = img[box[1]:box[3], box[0]:box[2]]
        Image.fromarray(crop.astype(np.uint8)).save(os.path.join(out, f"scene_label{i}.png"))
        want = norm(lab["text"])

        def share(text):
            m = difflib.SequenceMatcher(None, want, norm(text))
            return sum(b.size for b in m.get_matching_blocks()) / max(len(want), 1)

        # The best of three readings: near the label's colour (within 30 or 45: the light
        # theme's text is paler, and lines of the scene show through the label's
        # background) and off the background (upscaled 4x: Tesseract reads each best
        # at a different size).
        reads = [ocr_label(crop, lab.get("color"), 30), ocr_label(crop, lab.get("color"), 45),
                 ocr_label(crop, scale=4)] if crop.size else [""]
        text = max(reads, key=share)
        matched = share(text)
        read.append({"text": lab["text"], "read": text, "matched": round(matched, 2), "box": box})
        if matched < 0.7:
            failures.append(f"scene: the label {lab['text']!r} is not read in its box {box} "
                            f"(read {text!r}, {matched:.0%} of it)")
    return read


def lane_cover(key, expect):
    """The share of a panel's columns right of its legend its lanes must reach in `key`."""
    if "@early" in key:
        # Some column right of the legend: each lane arrives in batches of 10 s or 1024 rows,
        # so while the file streams in a panel's lanes can end up to a batch short of the
        # clock (on the 20 s panda-spacecraft, half the run).
        return 1e-9
    if "@live" in key:
        return expect.get("min_lane_columns_live", 0.4)
    return expect.get("min_lane_columns", 0.6)


def check_lanes(key, img, expect, failures, plot_area):
    """Per plot panel of the tab `key`, its lane pixels and the share of its columns that
    hold one; a failure for each below `min_lane_pixels` or `lane_cover`. With
    `min_pixels_per_lane`, each lane's own colour must also hold that many pixels right
    of the legend (a lane hidden under another, or not drawn, fails; lanes on the same
    values still show the wider one's edges; only on panels of `EACH_LANE_KINDS`). A
    panel's colours are `panel_colors`'."""
    threshold, cover = expect.get("min_lane_pixels", 400), lane_cover(key, expect)
    each = expect.get("min_pixels_per_lane")
    panels = []
    for cell in cells(key.split("@")[0], expect["methods"], plot_area):
        colors = panel_colors(cell, expect)
        n, f = lane_pixels(img, cell, colors)
        per_lane = [lane_pixels(img, cell, [c], right_of_legend=True)[0] for c in colors]
        if cell[1] not in EACH_LANE_KINDS:
            per_lane = []
        panels.append({"method": cell[0], "kind": cell[1], "rect": cell[2:],
                       "lane_pixels": n, "lane_columns": round(f, 3), "per_lane": per_lane})
        if n < threshold or f < cover:
            failures.append(f"{key}: panel {cell[0]} {cell[1]} at {cell[2:]} has {n} lane pixels "
                            f"in {f:.0%} of its columns (< {threshold} or < {cover:.0%})")
        for c, k in zip(colors, per_lane):
            if each is not None and k < each:
                failures.append(f"{key}: panel {cell[0]} {cell[1]} at {cell[2:]}: the lane in "
                                f"{c} has {k} pixels right of the legend (< {each})")
    return panels


def check_error_ticks(key, img, expect, out, failures, plot_area):
    """The y tick labels of the tab's contact error panels (the Mass tab's one, the
    Inertia error tab's six), read when the tab has a limit: on the Mass tab their span
    at most `max_error_span`, and on a tab of `error_bounds` (tab -> %) every label of the
    run within that bound of 0 %. A panel whose labels cannot be read fails. Returns per
    panel what was read."""
    tab, methods = key.split("@")[0], expect["methods"]
    bound = expect.get("error_bounds", {}).get(tab)
    if "contact" not in methods or (tab != "mass" and bound is None):
        return []
    found = [c for c in cells(tab, methods, plot_area) if c[0] == "contact" and c[1] == "errors"]
    read = []
    for i, cell in enumerate(found):
        name = key.replace("@", "_") + "_contact_error" + (f"{i}" if len(found) > 1 else "")
        span, nums, text = tick_span(img, cell, out, name)
        run = tick_run(nums)
        read.append({"rect": cell[2:], "span": span, "numbers": nums, "run": run, "text": text})
        where = f"{key}: contact error panel at {cell[2:]}: ticks {nums}"
        limit = expect.get("max_error_span", 2.0)
        if tab == "mass" and (span is None or span > limit):
            failures.append(f"{where} span {span} (> {limit} or unreadable)")
        if bound is not None and (len(run) < 2 or max(abs(v) for v in run) > bound):
            failures.append(f"{where} reach {max((abs(v) for v in run), default=None)} "
                            f"(> +-{bound} % or unreadable)")
    return read


def check_saved(out, expect, layout):
    """The checks on screenshots already in `out` (no viewer)."""
    failures, tabs = [], {}
    scene = os.path.join(out, "scene.png")
    if os.path.exists(scene) and expect.get("scene_labels"):
        tabs["scene"] = {"labels": check_scene_labels(pixels(scene), expect, out, failures, layout.scene)}
    for key in [*TABS, "mass@early"]:
        path = os.path.join(out, key.replace("@", "_") + ".png")
        if os.path.exists(path):
            before = os.path.join(out, f"{key}_before.png")
            b = pixels(before) if os.path.exists(before) and "@" not in key else None
            tabs[key] = check_tab(key, pixels(path), b, expect, out, failures, layout.plot_area)
    return {"tabs": tabs, "failures": failures}


def run(shoot, click, layout, out, expect, result, early=True):
    """Waits for the data, then shoots and checks the scene and each tab (the tabs of
    `layout.tabs`, clicked in TABS's order); fills `result`'s `screenshots`, `tabs`,
    `settled`, `loaded` and `failures`. GRAPPLE_VIEWER_TIMEOUT (s, 900) bounds the wait.
    `early`: check the Mass tab on the first frame past a third of the run too."""
    failures = result["failures"]
    timeout = float(os.environ.get("GRAPPLE_VIEWER_TIMEOUT", "900"))

    def save(img, path):
        Image.fromarray(img.astype(np.uint8)).save(path)

    if "end_s" in expect:
        def on_early(img, clock):
            name = "mass@early"
            save(img, os.path.join(out, "mass_early.png"))
            result["screenshots"][name] = os.path.join(out, "mass_early.png")
            result["tabs"][name] = dict(check_tab(name, img, None, expect, out, failures, layout.plot_area),
                                        clock_s=clock)

        ok, seen, text = wait_for_end(shoot, expect["end_s"], timeout, out, layout.time_strip,
                                      on_early if early else None)
        result["loaded"] = {"reached_end": ok, "clock_s": seen, "text": text.strip()}
        if not ok:
            failures.append(f"the time panel never reached {expect['end_s']} s (last read: {seen})")
    result["settled"]["scene"] = settle(shoot, 5.0, 120.0)
    path = os.path.join(out, "scene.png")
    png = shoot()
    with open(path, "wb") as f:
        f.write(png)
    before = pixels(png)
    result["screenshots"]["scene"] = path
    if expect.get("scene_labels"):
        result["tabs"]["scene"] = {"labels": check_scene_labels(before, expect, out, failures, layout.scene)}
    for key in TABS:
        if key not in layout.tabs:
            continue
        x, y = layout.tabs[key]
        click(x, y)
        result.setdefault("waited_for_change_s", {})[key] = wait_for_change(
            shoot, before, layout.plot_area, 90.0)
        result["settled"][key] = settle(shoot, 2.0, 120.0)
        path = os.path.join(out, f"{key}.png")
        save(before, os.path.join(out, f"{key}_before.png"))
        result["screenshots"][key] = path
        for attempt in range(1, ATTEMPTS + 1):
            png = shoot()
            with open(path, "wb") as f:
                f.write(png)
            img = pixels(png)
            found = []
            result["tabs"][key] = dict(check_tab(key, img, before, expect, out, found, layout.plot_area),
                                       attempts=attempt)
            if not found:
                break
            time.sleep(10.0)
        failures.extend(found)
        before = img


def start_stream(grapple, recording, url, out, pace="1"):
    """Starts `grapple identify RECORDING --rerun connect=URL --pace PACE --json` in its own
    process group, its JSON into OUT/live_grapple.json and its stderr into
    OUT/live_grapple.log;
    returns (process, wall time of its start)."""
    with open(os.path.join(out, "live_grapple.json"), "w") as so, \
            open(os.path.join(out, "live_grapple.log"), "w") as se:
        proc = subprocess.Popen(
            [grapple, "identify", recording, "--rerun", f"connect={url}", "--pace", pace, "--json"],
            stdout=so, stderr=se, start_new_session=True)
    return proc, time.time()


def changed_fraction(a, b, plot_area):
    """The share of the plot area's pixels that differ between screenshots `a` and `b`."""
    x0, y0, x1, y1 = plot_area
    return float((np.abs(a[y0:y1, x0:x1] - b[y0:y1, x0:x1]).max(axis=2) > 8).mean())


def first_title(img, plot_area):
    """Tesseract's text of the title bar of a tab's first (top left) plot panel."""
    x0, y0, _, _ = plot_area
    return ocr(img[y0:y0 + 25, x0:x0 + 460], psm=7).strip()


def shows(key, img, plot_area):
    """Whether the screenshot shows tab `key`: its first panel's title holds the tab's
    `title` (TABS), or, for a tab without one, its view shows the tab's `text`."""
    spec = TABS[key]
    if spec["title"] is None:
        found = []
        check_text(key, img, spec["text"], found, plot_area)
        return not found
    return spec["title"] in first_title(img, plot_area).replace(" ", "")


def run_live(shoot, click, layout, out, expect, result, stream, started, at_s=LIVE_AT_S):
    """The checks of a live stream (`stream`, started at wall time `started`) once the
    viewer's clock reads `at_s` s: the Mass tab as it is open, then each tab of
    `layout.tabs` clicked in TABS's order (Mass again last), each checked by `check_tab`
    (key `{tab}@live...`) on OUT/live_{name}.png, which must show the tab clicked (its
    first panel's title, `shows`: a click not taken, or undone by the stream, fails);
    then waits for the stream to end (grapple must exit 0); fills `result['live']`,
    `screenshots` and `failures`."""
    failures, live = result["failures"], result.setdefault("live", {})
    reached, clock, _ = wait_for_end(shoot, at_s + 0.5, 4 * at_s + 60, out, layout.time_strip,
                                     every=1.0)
    live["clock_reached_s"] = {"clock_s": clock, "stream_s": round(time.time() - started, 1)}
    if not reached:
        failures.append(f"live: the viewer's clock never reached {at_s} s (last read: {clock})")
    if stream.poll() is not None:
        failures.append(f"live: the stream ended before {at_s} s (exit {stream.returncode})")

    def check(name, key):
        path, tab = os.path.join(out, f"live_{name}.png"), key.split("@")[0]
        for attempt in (1, 2):
            png = shoot()
            with open(path, "wb") as f:
                f.write(png)
            img, found = pixels(png), []
            res = check_tab(key, img, None, expect, out, found, layout.plot_area)
            res["title"] = first_title(img, layout.plot_area)
            if not shows(tab, img, layout.plot_area):
                found.append(f"{key}: the screenshot does not show the {tab} tab (first panel: "
                             f"{res['title']!r}; a click not taken, or the tab reset by the stream)")
            if not found:
                break
            time.sleep(5.0)
        x0, y0, x1, y1 = layout.time_strip
        res.update(attempts=attempt, stream_s=round(time.time() - started, 1),
                   clock_s=max(clock_seconds(ocr(img[y0:y1, x0:x1], psm=11)), default=None))
        live[name], result["screenshots"][f"live_{name}"] = res, path
        failures.extend(found)

    check("mass_open", "mass@live_open")
    for key in TABS:
        if key not in layout.tabs:
            continue
        click(*layout.tabs[key])
        start = time.time()
        while time.time() - start < 30.0 and not shows(key, pixels(shoot()), layout.plot_area):
            time.sleep(1.0)
        check(key, f"{key}@live")
        live[key]["shown_after_s"] = round(time.time() - start, 1)
    # The stream runs to its end (a stream cut off leaves an error in the viewer's log).
    try:
        live["stream_exit"] = stream.wait(timeout=180.0)
    except subprocess.TimeoutExpired:
        live["stream_exit"] = None
    live["stream_ended_s"] = round(time.time() - started, 1)
    if live["stream_exit"] != 0:
        failures.append(f"live: grapple exited with {live['stream_exit']} (None: still running "
                        f"180 s after the checks; see live_grapple.log)")


def wait_for_change(shoot, before, plot_area, timeout, min_change=0.02):
    """Seconds until the plot area differs from `before` (a tab click taken), or None after
    `timeout`. Under load a software-rendered viewer can take a while to draw the new tab;
    a check made before it has would fail on the old view."""
    start = time.time()
    while time.time() - start < timeout:
        if changed_fraction(pixels(shoot()), before, plot_area) >= min_change:
            return round(time.time() - start, 1)
        time.sleep(1.0)
    return None


def stop_group(proc):
    """Stops a process's whole process group (it was started with start_new_session):
    SIGTERM, then SIGKILL after 10 s."""
    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 5)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            continue
        # The leader is gone; make sure its children are too.
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        return
