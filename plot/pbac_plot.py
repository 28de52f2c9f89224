"""Draws the figures of a JSON document as PNG files with matplotlib (the drawing half of
pbac::plot; plot/plot.h is the other half and documents every field).

    python3 pbac_plot.py figures.json      # or "-": the document on stdin
    python3 pbac_plot.py --check           # exit 0 when matplotlib can be imported

The document is {"figures": [{"path", "title", "footer", "width_px", "height_px",
"panels": [{"kind": "lines" | "bars" | "heatmap", ...}]}]}; numbers that are not finite arrive
as null and are not drawn. Each PNG is exactly width_px x height_px pixels: the figure size is
pixels / DPI and nothing trims it (no bbox_inches="tight").

Exit status: 0 when every figure was written; EXIT_NO_MATPLOTLIB when matplotlib (or numpy)
cannot be imported, so the caller can tell a missing package from a failed figure; 1 otherwise,
after one stderr line "cannot draw <path>: <reason>" (or "cannot draw figures: <reason>" for a
document that cannot be read).
"""

import json
import math
import sys

EXIT_NO_MATPLOTLIB = 17  # plot.cc's kExitNoMatplotlib

# Run as `python3 -c <this script>`, sys.path starts with the working directory: a stray
# matplotlib.py or numpy.py there must not shadow the installed packages.
sys.path = [p for p in sys.path if p not in ("", ".")]

try:
    import matplotlib

    matplotlib.use("Agg")  # no display: never opens a window, works without X
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.font_manager import FontProperties
    from matplotlib.ticker import FixedLocator, Formatter, LogLocator, NullFormatter
    from matplotlib.transforms import offset_copy
except ImportError as e:
    sys.stderr.write(f"cannot import matplotlib: {e}\n")
    sys.exit(EXIT_NO_MATPLOTLIB)

DPI = 100
TITLE_PT, SUBTITLE_PT, FOOTER_PT, LEGEND_PT = 14, 11, 8, 9
PT_PX = DPI / 72.0  # pixels per point


def floats(values):
    """JSON numbers (null for non-finite) as a float array with NaN in place of null."""
    return np.array([math.nan if v is None else float(v) for v in values or []], dtype=float)


class Human(Formatter):
    """Tick labels 5k, 10k, 150k or 1.5M, rather than matplotlib's offset text (1e5 at the end of
    the axis): one suffix for the whole axis, chosen by its largest tick, or on a log axis
    (per_tick) one per tick: 1, 10, 1k, 100k."""

    def __init__(self, per_tick=False):
        self.per_tick = per_tick

    def __call__(self, x, pos=None):
        top = abs(x) if self.per_tick else max((abs(v) for v in self.locs), default=abs(x))
        if x == 0:
            return "0"
        for threshold, unit, suffix in ((1e9, 1e9, "G"), (1e6, 1e6, "M"), (1e4, 1e3, "k")):
            if top >= threshold:
                return f"{x / unit:.4g}{suffix}"
        return f"{x:.4g}"


def colours_by_label(panels):
    """One colour per series label across the figure's panels, in order of first appearance, so
    "sac" has the same colour in every panel. An unlabelled series is keyed by its position."""
    keys = []
    for panel in panels:
        for i, s in enumerate(panel.get("series", [])):
            key = s.get("label") or f"#{i}"
            if key not in keys:
                keys.append(key)
    if len(keys) <= 10:
        tab10 = matplotlib.colormaps["tab10"]
        return {key: tab10(i) for i, key in enumerate(keys)}
    # tab20 holds a dark and a light shade of each hue, in pairs: all dark ones first, so that
    # neighbours in the legend differ in hue, not only in shade.
    tab20 = matplotlib.colormaps["tab20"]
    return {key: tab20((2 * i + (i // 10) % 2) % 20) for i, key in enumerate(keys)}


def series_colour(colours, s, i):
    return colours[s.get("label") or f"#{i}"]


def interval(ax, x, lo, hi, colour, capsize=4, lw=1.3):
    """Draws lo..hi at each x as a whisker with caps (drawn around the midpoint, so it is exactly
    the interval whatever the point value is)."""
    ok = np.isfinite(x) & np.isfinite(lo) & np.isfinite(hi)
    if ok.any():
        mid, half = (lo[ok] + hi[ok]) / 2, np.abs(hi[ok] - lo[ok]) / 2
        ax.errorbar(x[ok], mid, yerr=half, fmt="none", ecolor=colour, elinewidth=lw,
                    capsize=capsize, capthick=lw, zorder=2)


def no_data(ax):
    ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center",
            color="0.45", fontsize=12)


def sweep_ticks(ax, xs, log_x):
    """With few distinct x values (a parameter sweep: K = 2, 5, 10), tick exactly those values,
    unless two of them would sit so close that their labels overlap."""
    xs = np.unique(xs[np.isfinite(xs) & ((xs > 0) if log_x else True)])
    if len(xs) < 2 or len(xs) > 12:
        return False
    pos = np.log10(xs) if log_x else xs
    span = pos[-1] - pos[0]
    if span <= 0 or np.min(np.diff(pos)) / span < 0.07:
        return False
    ax.xaxis.set_major_locator(FixedLocator(xs))
    ax.xaxis.set_minor_locator(FixedLocator([]))
    ax.xaxis.set_major_formatter(Human(per_tick=log_x))
    return True


def log_ticks(ax, xs):
    """Plain-number ticks on a log x axis (1, 2, 5, 10 rather than matplotlib's 10^0, 10^1,
    which leave a one-decade axis with two labels); 1-2-5 steps up to three decades."""
    xs = xs[np.isfinite(xs) & (xs > 0)]
    decades = np.log10(xs.max() / xs.min()) if len(xs) else 1.0
    ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1, 2, 5) if decades <= 3 else (1,)))
    ax.xaxis.set_major_formatter(Human(per_tick=True))
    ax.xaxis.set_minor_formatter(NullFormatter())


def draw_lines(ax, panel, colours, marks):
    """Draws a line panel; appends each drawn polyline (data coordinates, steps expanded) to
    marks, which place_legend keeps clear."""
    bounds = panel.get("bounds", "band")
    step = bool(panel.get("step", False))
    log_x = bool(panel.get("log_x", False))
    if log_x:
        ax.set_xscale("log")
    all_x, drawn, labelled = [], False, False
    for i, s in enumerate(panel.get("series", [])):
        x, y = floats(s.get("x")), floats(s.get("y"))
        lo, hi = floats(s.get("lo")), floats(s.get("hi"))
        colour = series_colour(colours, s, i)
        label = s.get("label") or None
        labelled |= label is not None
        ok = np.isfinite(x) & np.isfinite(y)
        drawn |= bool(ok.any()) or (len(lo) > 0 and bool(np.isfinite(lo).any()))
        all_x.append(x[np.isfinite(x)])
        has_bounds = len(lo) == len(x) and len(hi) == len(x) and len(x) > 0
        if has_bounds and bounds == "band":
            band = np.isfinite(x) & np.isfinite(lo) & np.isfinite(hi)
            ax.fill_between(x, lo, hi, where=band, color=colour, alpha=0.2, linewidth=0,
                            step="post" if step else None, interpolate=not step, zorder=1)
            for edge in (lo, hi):
                marks.append(np.column_stack([x, np.where(band, edge, np.nan)]))
        elif has_bounds and bounds == "error_bars":
            interval(ax, x, lo, hi, colour)
            marks.extend(np.array([[xi, a], [xi, b]]) for xi, a, b in zip(x, lo, hi))
        # Non-finite points split the line instead of joining its neighbours across the gap.
        xp, yp = np.where(ok, x, np.nan), np.where(ok, y, np.nan)
        if len(xp):
            # As drawn: a step holds y[i] until x[i + 1].
            marks.append(np.column_stack([np.repeat(xp, 2)[1:], np.repeat(yp, 2)[:-1]]) if step
                         else np.column_stack([xp, yp]))
        if step:
            ax.step(xp, yp, where="post", color=colour, linewidth=1.8, label=label, zorder=3)
        else:
            few = ok.sum() <= 30
            ax.plot(xp, yp, color=colour, linewidth=1.8, marker="o" if few else None,
                    markersize=5, label=label, zorder=3)
            # A point between two gaps draws no line segment: mark it so it stays visible.
            prev_ok, next_ok = np.r_[False, ok[:-1]], np.r_[ok[1:], False]
            alone = ok & ~prev_ok & ~next_ok
            if not few and alone.any():
                ax.plot(x[alone], y[alone], linestyle="none", marker="o", markersize=4,
                        color=colour, zorder=3)
    if not drawn:
        no_data(ax)
    xs = np.concatenate(all_x) if all_x else np.array([])
    if step or not sweep_ticks(ax, xs, log_x):
        if log_x:
            log_ticks(ax, xs)
        else:
            ax.xaxis.set_major_formatter(Human())
    ax.yaxis.set_major_formatter(Human())
    ax.grid(True, color="0.88", linewidth=0.8)
    ax.set_axisbelow(True)
    return labelled


def draw_bars(ax, panel, colours, panel_width_px, marks):
    """Draws a bar panel; appends each whisker (data coordinates) to marks."""
    categories = panel.get("categories", [])
    series = panel.get("series", [])
    n_cat, n_ser = len(categories), max(1, len(series))
    width = 0.8 / n_ser
    centres = np.arange(n_cat, dtype=float)
    labelled = False
    for i, s in enumerate(series):
        y, lo, hi = floats(s.get("y")), floats(s.get("lo")), floats(s.get("hi"))
        colour = series_colour(colours, s, i)
        label = s.get("label") or None
        labelled |= label is not None
        pos = centres - 0.4 + width * (i + 0.5)
        ax.bar(pos, np.where(np.isfinite(y), y, 0.0), width=width * 0.92, color=colour,
               label=label, zorder=2)
        if len(lo) == n_cat and len(hi) == n_cat:
            interval(ax, pos, lo, hi, "0.15", capsize=min(4.0, 60.0 * width), lw=1.1)
            marks.extend(np.array([[p, a], [p, b]]) for p, a, b in zip(pos, lo, hi))
    ax.set_xticks(centres)
    ax.set_xticklabels(categories)
    ax.set_xlim(-0.6, n_cat - 0.4)
    # Category names wider than their slot are tilted so neighbours do not overlap.
    longest = max((len(c) for c in categories), default=0)
    if n_cat and longest * 7.5 > 0.8 * panel_width_px / n_cat:
        for t in ax.get_xticklabels():
            t.set_rotation(30)
            t.set_horizontalalignment("right")
            t.set_rotation_mode("anchor")
    ax.yaxis.set_major_formatter(Human())
    ax.grid(True, axis="y", color="0.88", linewidth=0.8)
    ax.set_axisbelow(True)
    if not series or n_cat == 0:
        no_data(ax)
    return labelled


def covers_marks(ax, legend, renderer, marks):
    """Whether the legend's box hides part of a line, whisker or bar."""
    box = legend.get_window_extent(renderer).padded(4)
    for patch in ax.patches:
        if patch.get_window_extent(renderer).overlaps(box):
            return True
    for xy in marks:
        pts = ax.transData.transform(xy)  # log axes map x <= 0 to non-finite: dropped below
        a, b = pts[:-1], pts[1:]
        ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
        t = np.linspace(0.0, 1.0, 64)[:, None, None]
        samples = np.concatenate([(a[ok] + t * (b[ok] - a[ok])).reshape(-1, 2),
                                  pts[np.isfinite(pts).all(axis=1)]])
        inside = ((samples[:, 0] >= box.x0) & (samples[:, 0] <= box.x1) &
                  (samples[:, 1] >= box.y0) & (samples[:, 1] <= box.y1))
        if inside.any():
            return True
    return False


def place_legend(fig, ax, renderer, marks):
    """The legend goes inside the axes where it hides no line, band edge, whisker or bar:
    matplotlib's "best" first (which looks at lines and bars but not at bands), then the corners
    and edges. Where every place would hide data (many series, data everywhere) it goes below
    the panel, under the x label, in as many columns as fit. Called after a layout pass
    (positions are known); the final layout then makes room for it."""
    for loc in ("best", "upper right", "upper left", "lower right", "lower left", "center right",
                "center left", "upper center", "lower center"):
        legend = ax.legend(loc=loc, fontsize=LEGEND_PT, framealpha=0.85)
        if not covers_marks(ax, legend, renderer, marks):
            return
        legend.remove()
    axes_box = ax.get_window_extent(renderer)
    below = axes_box.y0 - ax.get_tightbbox(renderer).y0  # tick labels and x label, pixels
    handles, labels = ax.get_legend_handles_labels()
    font = FontProperties(size=LEGEND_PT)
    widest = max(renderer.get_text_width_height_descent(s, font, ismath=False)[0]
                 for s in labels)
    ncol = int(max(1, min(len(labels), axes_box.width // (widest + 48))))
    ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0),
              bbox_transform=offset_copy(ax.transAxes, fig=fig, y=-(below + 4), units="dots"),
              ncol=ncol, fontsize=LEGEND_PT, frameon=False)


def draw_heatmap(fig, ax, panel):
    rows, cols = int(panel["rows"]), int(panel["cols"])
    grid = floats(panel.get("grid")).reshape(rows, cols)  # row 0 is the bottom row (y_min)
    extent = (panel["x_min"], panel["x_max"], panel["y_min"], panel["y_max"])
    image = ax.imshow(grid, origin="lower", extent=extent, aspect="auto", cmap="viridis",
                      interpolation="nearest")
    bar = fig.colorbar(image, ax=ax)
    bar.set_label("count", fontsize=10.5)
    bar.ax.tick_params(labelsize=9)
    ax.xaxis.set_major_formatter(Human())
    ax.yaxis.set_major_formatter(Human())


def wrap_to_width(text, renderer, max_px):
    """Breaks a one-line text that is wider than max_px into two lines at a space (panel
    titles), before fit_width shrinks what is still too wide."""
    s = text.get_text()
    if "\n" in s or " " not in s or text.get_window_extent(renderer).width <= max_px:
        return
    middle = len(s) // 2
    spaces = [i for i, c in enumerate(s) if c == " "]
    cut = min(spaces, key=lambda i: abs(i - middle))
    text.set_text(s[:cut] + "\n" + s[cut + 1:])


def fit_width(text, renderer, max_px, vertical=False):
    """Shrinks a text's font (not below 5 pt) until it is at most max_px long: wide for a
    horizontal text (titles, footers), tall for a vertical one (y labels)."""
    for _ in range(8):
        box = text.get_window_extent(renderer)
        length = box.height if vertical else box.width
        if length <= max_px:
            return
        text.set_fontsize(max(5.0, text.get_fontsize() * max_px / length * 0.98))


def draw_figure(f):
    w, h = int(f["width_px"]), int(f["height_px"])
    # Agg truncates width_in * dpi to whole pixels, and 903 / 100 * 100 is 902.99999999999989:
    # a hair over w / DPI gives exactly w.
    fig = Figure(figsize=((w + 0.01) / DPI, (h + 0.01) / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    renderer = fig.canvas.get_renderer()

    title_lines = f["title"].split("\n") if f.get("title") else []
    top = 8.0  # pixels from the top edge
    texts = []
    for i, line in enumerate(title_lines):
        size = TITLE_PT if i == 0 else SUBTITLE_PT
        t = fig.text(0.5, 1 - top / h, line, ha="center", va="top", fontsize=size,
                     fontweight="bold" if i == 0 else "normal")
        texts.append(t)
        top += size * PT_PX * 1.45
    footer_px = 0.0
    if f.get("footer"):
        t = fig.text(8 / w, 5 / h, f["footer"], ha="left", va="bottom", fontsize=FOOTER_PT,
                     color="0.35")
        texts.append(t)
        footer_px = FOOTER_PT * PT_PX * 1.4 + 8
    for t in texts:
        fit_width(t, renderer, w - 16)

    panels = f.get("panels", [])
    # The panels are laid out by constrained layout inside the band between title and footer,
    # which makes room for every tick label, axis label, panel title and colour bar.
    header = top + 4 if title_lines else 4.0
    body = (0, footer_px / h, 1, 1 - (header + footer_px) / h)  # left, bottom, width, height
    fig.set_layout_engine("constrained", rect=body, w_pad=8 / DPI, h_pad=6 / DPI, wspace=0.04)
    colours = colours_by_label(panels)
    axes = fig.subplots(1, max(1, len(panels)), squeeze=False)[0]
    legends = []  # (axes, marks) of the panels with a legend
    for ax, panel in zip(axes, panels):
        kind = panel.get("kind", "lines")
        marks = []
        if kind == "lines":
            if draw_lines(ax, panel, colours, marks):
                legends.append((ax, marks))
        elif kind == "bars":
            if draw_bars(ax, panel, colours, w / len(panels), marks):
                legends.append((ax, marks))
        elif kind == "heatmap":
            draw_heatmap(fig, ax, panel)
        else:
            raise ValueError(f"unknown panel kind {kind!r}")
        ax.set_title(panel.get("title", ""), fontsize=12, fontweight="bold")
        ax.set_xlabel(panel.get("x_label", ""), fontsize=10.5)
        ax.set_ylabel(panel.get("y_label", ""), fontsize=10.5)
        ax.tick_params(labelsize=9)
    if not panels:
        no_data(axes[0])
    # A first layout pass says where each panel is and how large: legends are placed clear of
    # the data, panel titles longer than their panel are wrapped, and what is still too long
    # (titles, axis labels) is shrunk to fit.
    fig.canvas.draw()
    for ax, marks in legends:
        place_legend(fig, ax, renderer, marks)
    for ax in axes:
        box = ax.get_window_extent(renderer)
        wrap_to_width(ax.title, renderer, box.width)
        fit_width(ax.title, renderer, box.width)
        fit_width(ax.xaxis.label, renderer, box.width)
        fit_width(ax.yaxis.label, renderer, box.height, vertical=True)
    fig.savefig(f["path"], dpi=DPI, format="png")


def main(argv):
    if len(argv) != 2:
        sys.stderr.write("usage: pbac_plot.py FIGURES.json | - | --check\n")
        return 2
    if argv[1] == "--check":
        return 0
    try:
        if argv[1] == "-":
            doc = json.load(sys.stdin)
        else:
            with open(argv[1], encoding="utf-8") as src:
                doc = json.load(src)
        figures = doc["figures"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        source = "stdin" if argv[1] == "-" else argv[1]
        sys.stderr.write(f"cannot draw figures: cannot read {source}: {e}\n")
        return 1
    for f in figures:
        path = f.get("path", "?")
        try:
            draw_figure(f)
        except Exception as e:  # one line naming the figure, for the caller's error message
            reason = " ".join(f"{type(e).__name__}: {e}".split())
            sys.stderr.write(f"cannot draw {path}: {reason}\n")
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
