"""Margins fixed in inches, checked once the figure is drawn; a tight layout only where they fail.

matplotlib's `tight_layout` measures every label by laying the whole figure out once more before
it is drawn (`python benchmarks/figures.py` times a run's figures both ways). Fixed margins cost
nothing, and nearly always fit, since the labels of a run's figures are short. Whether they fit
is known from the drawing itself: `png` draws the figure, then asks each axes for the box of
everything it drew (its tick labels, axis labels, title, legend), which the drawing has measured
already. If a box leaves the figure, or two axes' boxes overlap (a long tick label reaching the
next plot), the figure is laid out tight and drawn again: a figure is never written with a label
cut off.
"""

from __future__ import annotations

import io

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 110  # the PNGs' resolution [dots per inch]

# [in]: room for the tick labels and the axis label left, the tick labels and the t axis's
# label below, the title above, a little on the right; between the rows of a grid (the t axis
# is shared: no tick labels in between), and between its columns (the right column's labels)
LEFT, RIGHT, BOTTOM, TOP = 0.85, 0.2, 0.5, 0.35
BETWEEN_ROWS, BETWEEN_COLUMNS = 0.25, 1.0


def new_figure(figsize: tuple[float, float]) -> Figure:
    """A figure on its own Agg canvas (no pyplot: the session's backend is left as it is)."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def fixed_margins(fig: Figure, right: float = RIGHT) -> None:
    """Place the figure's grid of axes with margins in inches (`right`: room for a legend)."""
    grid = fig.axes[0].get_gridspec() if fig.axes else None
    if grid is None:  # no axes, or axes placed by hand: left where they are
        return
    width, height = fig.get_size_inches()
    rows, columns = grid.get_geometry()
    plot_height = (height - BOTTOM - TOP - BETWEEN_ROWS * (rows - 1)) / rows
    plot_width = (width - LEFT - right - BETWEEN_COLUMNS * (columns - 1)) / columns
    fig.subplots_adjust(
        left=LEFT / width,
        right=1.0 - right / width,
        bottom=BOTTOM / height,
        top=1.0 - TOP / height,
        hspace=BETWEEN_ROWS / plot_height,  # (a fraction of the mean plot height)
        wspace=BETWEEN_COLUMNS / plot_width,
    )


def fits(fig: Figure) -> bool:
    """Whether everything each axes drew lies in the figure, and no two axes' drawings overlap.

    Call after drawing at the figure's own dpi: the renderer and the labels' sizes are then the
    drawing's.
    """
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    boxes = [ax.get_tightbbox(renderer) for ax in fig.axes]
    page = fig.bbox
    for k, box in enumerate(boxes):
        if box is None:
            continue
        if box.x0 < page.x0 or box.y0 < page.y0 or box.x1 > page.x1 or box.y1 > page.y1:
            return False
        if any(other is not None and box.overlaps(other) for other in boxes[k + 1 :]):
            return False
    return True


def png(fig: Figure) -> bytes:
    """The figure as PNG bytes at `DPI`: as laid out if it fits (`fits`), else laid out tight."""
    fig.set_dpi(DPI)
    drawn = _draw(fig)
    if fits(fig):
        return drawn
    fig.tight_layout()
    return _draw(fig)


def _draw(fig: Figure) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi="figure")
    return buffer.getvalue()
