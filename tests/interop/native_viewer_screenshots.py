"""Opens a grapple .rrd in Rerun's NATIVE viewer (`rerun --hide-welcome-screen FILE.rrd`
of rerun-sdk 0.36.3) on a virtual X display (Debian's `Xvfb`, 1600x1000x24) with software
rendering, saves screenshots of the Scene and of every tab
and runs on them the checks of the web viewer's script (viewer_checks.py, issue 24): the
time panel's clock (Tesseract) reaches the recording's end, each tab click changes the
plot area, every plot panel holds its lanes' colours, the contact mass error panel's y tick
labels span at most `max_error_span`.

Usage: python native_viewer_screenshots.py RERUN_BIN FILE.rrd OUT_DIR
       python native_viewer_screenshots.py --live RERUN_BIN GRAPPLE_BIN FILE.mcap OUT_DIR
       python native_viewer_screenshots.py --check OUT_DIR   (the checks on saved screenshots)

`--live`: the viewer starts empty, listening on a free gRPC port, and `grapple identify
FILE.mcap --rerun connect=rerun+http://127.0.0.1:PORT/proxy --pace 1` streams to it at
recording speed; once the viewer's clock reads 30 s the Mass tab as it is open, then
every tab (Centroid, Inertia, Inertia error, Residuals, Identifiability, Summary, Telemetry, then Mass) clicked in turn, are checked (viewer_checks.run_live:
the screenshot shows the tab clicked, every plot panel has its lanes, the contact error
panels' y ticks within `error_bounds`), as OUT_DIR/live_{tab}.png; grapple's JSON and stderr are
OUT_DIR/live_grapple.json and live_grapple.log, the viewer's log live_viewer.log.

The expectations come as JSON in GRAPPLE_VIEWER_EXPECT, as for viewer_screenshots.py.
Prints one JSON object: the screenshots written, the wgpu adapter the viewer reported,
its log lines at level WARN and ERROR (an ERROR or a panic is a failure, as a console
error is in the web test), whether the picture settled, what was measured, the run's
seconds, and `failures` (empty when every check passed). The viewer's whole log is
OUT_DIR/viewer.log.

Rendering: wgpu's Vulkan backend (`--renderer vulkan`) on Mesa's lavapipe, the CPU Vulkan
driver of Debian's `mesa-vulkan-drivers` (the only Vulkan device there is, so no GPU is
touched). Xvfb runs without its Composite extension: with it, Xvfb offers a 32-bit ARGB
visual, winit takes it for the viewer's transparent window, and lavapipe's presents to it
never reach the screen (an all-black display, though the viewer renders: its own
`--screenshot-to` shows the frame). wgpu's GL backend on Mesa's llvmpipe
(GRAPPLE_NATIVE_RENDERER=gl, LIBGL_ALWAYS_SOFTWARE=1) does not start with Debian 12's Mesa
22.3: "Adapter does not support drawing to texture format R32Float".
The viewer gets a fresh HOME (and XDG folders) per run, so no layout or setting a user's
own viewer saved (app.ron) changes what it shows, and its gRPC server a free port.
Screenshots are ImageMagick's `import -window root` of the X display, clicks `xdotool`'s.
Needs `Xvfb`, `xdotool`, `import` and `tesseract` on PATH.
"""

import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time

import viewer_checks as checks
from viewer_checks import HEIGHT, WIDTH

# The layout of the native viewer's window filling the 1600x1000 display (no window
# manager, so no decorations; rerun's `--window-size` sizes it, xdotool moves it to 0,0)
# with grapple's blueprint (side panels collapsed), at one pixel per point. Measured on
# a screenshot of panda-spacecraft's Mass tab: the tab titles' centres are those of the
# words' boxes Tesseract (tsv) found in the tab bar (rows 28 to 53, x4), "Inertia error"
# the middle of its two words; the plot grid starts right of the 1-px separator of the
# Scene column (x 640) and at the top of the first panel's title bar (y 53, below the tab
# bar's rows 29 to 52) and ends at the collapsed time panel's top line (y 970), from the
# rows and columns where the panel background (13, 13, 13) begins and ends. Within 3 px
# of the web viewer's. Overrides: GRAPPLE_TAB_POSITIONS, GRAPPLE_PLOT_AREA (JSON).
TAB_POSITIONS = {"mass": [682, 41], "centroid": [757, 41], "inertia": [834, 41],
                 "inertia_error": [920, 41], "residuals": [1015, 41],
                 "identifiability": [1118, 41], "summary": [1213, 41], "telemetry": [1301, 41]}
PLOT_AREA = [641, 53, 1600, 970]
# The collapsed time panel's strip at the bottom of the window, where its clock is.
TIME_STRIP = [0, 970, 1600, 1000]
# Seconds from the window's appearance to the first screenshot: the viewer's start-up
# notifications (Docker, software rasterizer, the adapter, the gRPC port, "Loading")
# cover the top right of the plot grid for their first seconds (gone after 12 s in a run
# on 2 cores).
STARTUP_S = 15.0


def layout(tab_positions=TAB_POSITIONS):
    return checks.Layout(tab_positions, PLOT_AREA, TIME_STRIP)


def start_xvfb():
    """Starts Xvfb on a free display (it picks the number itself, -displayfd) in its own
    process group; returns (process, ":N")."""
    r, w = os.pipe()
    xvfb = subprocess.Popen(
        # No Composite: see the module's doc (a 32-bit visual shows lavapipe's frames black).
        ["Xvfb", "-displayfd", str(w), "-screen", "0", f"{WIDTH}x{HEIGHT}x24", "-nolisten", "tcp",
         "-noreset", "-extension", "Composite"],
        pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    if not number:
        checks.stop_group(xvfb)
        raise SystemExit("Xvfb did not start (no display number)")
    return xvfb, f":{number}"


def x_env(display, home):
    """The viewer's environment: the X display, Mesa in software, a fresh HOME."""
    env = {k: v for k, v in os.environ.items() if k not in ("WAYLAND_DISPLAY",)}
    env.update(DISPLAY=display, LIBGL_ALWAYS_SOFTWARE="1", CI=os.environ.get("CI", "false"),
               HOME=home, NO_COLOR="1")
    for var, sub in (("XDG_DATA_HOME", "data"), ("XDG_CONFIG_HOME", "config"),
                     ("XDG_CACHE_HOME", "cache"), ("XDG_RUNTIME_DIR", "runtime")):
        env[var] = os.path.join(home, sub)
        os.makedirs(env[var], mode=0o700, exist_ok=True)
    return env


def run(args, env, timeout=60):
    return subprocess.run(args, env=env, capture_output=True, text=True, timeout=timeout)


def find_window(env, viewer, timeout):
    """The viewer's X window id (its title starts with "Rerun"), once it is mapped."""
    end = time.time() + timeout
    while time.time() < end:
        if viewer.poll() is not None:
            return None
        out = run(["xdotool", "search", "--onlyvisible", "--name", "^Rerun"], env)
        ids = out.stdout.split()
        if ids:
            return ids[-1]
        time.sleep(1.0)
    return None


def log_lines(path, *words):
    """The lines of the viewer's log (`2026-...Z  WARN target: message`) holding one of
    `words`."""
    try:
        with open(path, errors="replace") as f:
            return [l.rstrip() for l in f if any(w in l for w in words)]
    except OSError:
        return []


def session(rerun, out, target, body, log_name="viewer.log"):
    """Starts Xvfb and the viewer on it (`target`: its arguments after the options, a file
    or none), places its window, and calls `body(shoot, click, port, result)` (port: the
    viewer's gRPC port); then stops both. Returns the result: what `body` filled, the
    viewer log's (OUT/`log_name`) WARN and ERROR lines (an ERROR or a panic is a failure), the adapter, the
    seconds taken."""
    renderer = os.environ.get("GRAPPLE_NATIVE_RENDERER", "vulkan")
    os.makedirs(out, exist_ok=True)
    result = {"screenshots": {}, "renderer": None, "log_errors": [], "settled": {}, "tabs": {},
              "failures": []}
    t0 = time.time()
    xvfb, display = start_xvfb()
    home = tempfile.mkdtemp(prefix="grapple-native-viewer-")
    env = x_env(display, home)
    log_path = os.path.join(out, log_name)
    viewer, log, port = None, open(log_path, "w"), checks.free_port()
    try:
        viewer = subprocess.Popen(
            [rerun, "--hide-welcome-screen", "--renderer", renderer, "--port", str(port),
             "--window-size", f"{WIDTH}x{HEIGHT}", *target],
            stdout=log, stderr=subprocess.STDOUT, env=dict(env, RUST_LOG="info"),
            # Its own process group: the pip `rerun` entry point is a wrapper that starts
            # the real viewer binary as a child, which a terminate() of the wrapper leaves
            # running.
            start_new_session=True,
        )
        t1 = time.time()
        window = find_window(env, viewer, 120)
        if window is None:
            raise SystemExit(f"no viewer window on {display} (see {log_path})")
        result["window_s"] = round(time.time() - t1, 1)
        # No window manager: place and size the window ourselves, to fill the display.
        # (No --sync: it waits for a change, forever when the window is already there.)
        run(["xdotool", "windowmove", window, "0", "0"], env)
        run(["xdotool", "windowsize", window, str(WIDTH), str(HEIGHT)], env)
        time.sleep(1.0)

        def shoot():
            return subprocess.run(["import", "-window", "root", "png:-"], env=env,
                                  capture_output=True, check=True, timeout=60).stdout

        def click(x, y):
            run(["xdotool", "mousemove", "--sync", str(x), str(y), "sleep", "0.3", "click", "1"], env)

        body(shoot, click, port, result)
        # Read while the viewer runs (its shutdown is no part of the check).
        result["log_errors"] = log_lines(log_path, " ERROR ", "panicked")
        for line in result["log_errors"]:
            result["failures"].append(f"viewer log: {line}")
    finally:
        if viewer is not None:
            checks.stop_group(viewer)
        checks.stop_group(xvfb)
        log.close()
        shutil.rmtree(home, ignore_errors=True)
    result["renderer"] = [l.split("wgpu adapter ", 1)[1] for l in log_lines(log_path, "wgpu adapter ")]
    result["log_warnings"] = log_lines(log_path, " WARN ")
    result["seconds"] = round(time.time() - t0, 1)
    return result


def wait_port(port, timeout):
    """True once something accepts connections on 127.0.0.1:`port`."""
    end = time.time() + timeout
    while time.time() < end:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return True
        except OSError:
            time.sleep(0.5)
    return False


def live(shoot, click, port, result, grapple, recording, out, expect, tabs):
    """The live check's body: streams `recording` from `grapple` at recording speed into
    the viewer's gRPC port and checks its tabs 30 s in (viewer_checks.run_live)."""
    if not wait_port(port, 60):
        raise SystemExit(f"the viewer's gRPC port {port} never opened")
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    stream, started = checks.start_stream(grapple, recording, url, out)
    try:
        checks.run_live(shoot, click, layout(tabs), out, expect, result, stream, started)
    finally:
        checks.stop_group(stream)


def main():
    expect = json.loads(os.environ.get("GRAPPLE_VIEWER_EXPECT", "{}"))
    global PLOT_AREA
    PLOT_AREA = json.loads(os.environ.get("GRAPPLE_PLOT_AREA", json.dumps(PLOT_AREA)))
    if sys.argv[1] == "--check":
        json.dump(checks.check_saved(sys.argv[2], expect, layout()), sys.stdout, indent=1)
        return
    tabs = dict(TAB_POSITIONS, **json.loads(os.environ.get("GRAPPLE_TAB_POSITIONS", "{}")))
    if sys.argv[1] == "--live":
        rerun, grapple, recording, out = sys.argv[2:6]
        os.makedirs(out, exist_ok=True)
        result = session(rerun, out, [], lambda shoot, click, port, res: live(
            shoot, click, port, res, grapple, recording, out, expect, tabs), "live_viewer.log")
    else:
        rerun, rrd, out = sys.argv[1], sys.argv[2], sys.argv[3]

        def load(shoot, click, port, res):
            # No check of the Mass tab while the file streams in (the web script's
            # mass@early): the native viewer reads the file from disk, and its clock reads
            # the end within a second, on frames where some chunks have not arrived (lanes
            # in the default colours, empty error panels) under the start-up
            # notifications. A fixed wait lets those notifications (top right, over the
            # momentum panels) expire.
            time.sleep(STARTUP_S)
            checks.run(shoot, click, layout(tabs), out, expect, res, early=False)

        result = session(rerun, out, [rrd], load)
    json.dump(result, sys.stdout, indent=1)


if __name__ == "__main__":
    main()
