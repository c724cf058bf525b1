"""Issue 24, item 3: lanes of a tab that was not open while the recording loaded.

Writes a small .rrd shaped like grapple's (series sent with send_columns in 1024-row
batches, 20 rows/s for 100 s, two tabs of time series panels, follow mode), with or
without a TimeAxis over the whole run; hidden_tab_view.py opens it and measures the
hidden tab's lanes. Result (rerun 0.36.3, web viewer, SwiftShader): with the default
time axis the hidden tab draws every lane whole inside the viewer's window of the 30 s
around the cursor (the right 40 % of each panel empty), so grapple's partial drawing is
not reproduced by this shape of data alone; in grapple's .rrd it goes away once the time
axis spans the whole run (docs/design.md section 7, "What the viewer shows").

Usage: python hidden_tab_repro.py OUT.rrd [whole]"""
import sys
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

out = sys.argv[1]
whole = len(sys.argv) > 2 and sys.argv[2] == "whole"
rr.init("repro_partial")
t = np.arange(0, 100, 0.05)
kw = {}
if whole:
    kw["axis_x"] = rrb.archetypes.TimeAxis(view_range=rr.TimeRange(start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()))
views = lambda tab: [rrb.TimeSeriesView(name=f"{tab} {k}", origin=f"/{tab}/{k}", **kw) for k in range(4)]
bp = rrb.Blueprint(
    rrb.Tabs(rrb.Grid(*views("a"), name="Alpha"), rrb.Grid(*views("b"), name="Bravo")),
    rrb.TimePanel(state="collapsed", play_state="following", timeline="time"),
    collapse_panels=True,
)
rr.save(out, default_blueprint=bp)
colors = [[70, 140, 255], [190, 110, 255], [0, 215, 230]]
for start in range(0, len(t), 1024):
    tt = t[start:start + 1024]
    for tab in "ab":
        for k in range(4):
            for e in range(3):
                path = f"/{tab}/{k}/{e}"
                if start == 0:
                    rr.log(path, rr.SeriesLines(colors=[colors[e]], widths=[3.0 - e], names=[f"lane {e}"]), static=True)
                rr.send_columns(path, indexes=[rr.TimeColumn("time", duration=tt)],
                                columns=rr.Scalars.columns(scalars=np.sin(tt / (3 + k + e)) + 0.1 * e))
