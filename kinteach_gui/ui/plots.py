"""pyqtgraph plots of the screens: one style, downsampling and clip-to-view on every plot."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt

#: Distinct, colour-blind-friendly pens for up to 7 joints (Okabe–Ito).
SERIES_COLORS = ((0, 114, 178), (230, 159, 0), (0, 158, 115), (204, 121, 167), (86, 180, 233), (213, 94, 0), (120, 120, 120))
AXIS_NAMES = ("x", "y", "z")


def make_plot(title: str, left: str, left_units: str | None = None, bottom: str = "time", bottom_units: str | None = "s",
              legend: bool = True, grid: bool = True) -> pg.PlotWidget:
    """A white plot with a title, axis labels, (optionally) a grid and a legend.

    Live plots go without the grid: its lines are redrawn on every frame and cost more than the data.
    """
    plot = pg.PlotWidget()
    plot.setBackground("w")
    plot.setTitle(title, color="#34434d", size="10pt")
    plot.setLabel("left", left, units=left_units)
    plot.setLabel("bottom", bottom, units=bottom_units)
    for side in ("left", "bottom"):  # fixed units: a force axis used to flip between mN and N with the data
        plot.getAxis(side).enableAutoSIPrefix(False)
    if grid:
        plot.showGrid(x=True, y=True, alpha=0.2)
    plot.setDownsampling(auto=True, mode="peak")
    plot.setClipToView(True)
    plot.setMinimumHeight(150)
    if legend:
        # In a row of its own under the time axis (the plot item's layout row 4), not over the data: it covered
        # the curves' tops. Dark 8 pt text (it was 7 pt light grey), one row.
        item = plot.getPlotItem()
        item.legend = ShortLegend(labelTextSize="8pt", labelTextColor="#222222", colCount=7, pen=None,
                                  verSpacing=-6, horSpacing=12)
        item.layout.addItem(item.legend, 4, 1)
    return plot


class ShortLegend(pg.LegendItem):
    """A legend that names joints as people say them ("shoulder pan" for ``shoulder_pan_joint``): a row of
    six UR joints then fits a plot 600 px wide (the full names were cut off at 1280×720)."""

    def addItem(self, item, name: str) -> None:  # noqa: N802 (pyqtgraph's name)
        super().addItem(item, short_name(name))


def short_name(name: str) -> str:
    """``shoulder_pan_joint`` → ``shoulder pan``; other names unchanged but for underscores."""
    return str(name).removesuffix("_joint").replace("_", " ")


def pen(index: int, dashed: bool = False, width: float = 1.6) -> pg.QtGui.QPen:
    style = Qt.PenStyle.DashLine if dashed else Qt.PenStyle.SolidLine
    return pg.mkPen(SERIES_COLORS[index % len(SERIES_COLORS)], width=width, style=style)


class RollingPlot:
    """The last ``window_s`` seconds of a multi-channel signal, redrawn with ``setData``.

    ``append`` only stores; ``redraw`` updates the curves, so a screen takes data at any rate
    and draws at its own. The time axis shows seconds before the newest sample, a fixed range
    [-window_s, 0]: its ticks never change, so the axis is not re-rendered on every frame, and
    at most `MAX_POINTS` samples per curve are drawn (a plot is a few hundred pixels wide).
    """

    MAX_POINTS = 800

    def __init__(self, plot: pg.PlotWidget, names: tuple[str, ...], window_s: float = 5.0, rate_hz: float = 500.0,
                 legend: bool = True) -> None:
        self.plot = plot
        self.names = names
        self._capacity = int(120 * rate_hz) + 16  # two minutes; a longer window shows the last two minutes
        self._t = np.zeros(self._capacity)
        self._values = np.zeros((self._capacity, len(names)))
        self._count = 0
        self._dirty = False
        self.curves = [plot.plot(pen=pen(i, width=1), name=name if legend else None)
                       for i, name in enumerate(names)]
        self.set_window(window_s)

    def set_window(self, window_s: float, live: bool = True) -> None:
        """Show the last ``window_s`` seconds [s]: before now (``live``) or on the data's own time axis."""
        self.window_s = float(window_s)
        self.live = live
        item = self.plot.getPlotItem()
        item.enableAutoRange(x=not live, y=not live)
        self._y_range: tuple[float, float] | None = None
        self.plot.setLabel("bottom", "time before now" if live else "time", units="s")
        if live:
            item.setXRange(-self.window_s, 0.0, padding=0.01)
        self._dirty = True

    def clear(self) -> None:
        self._count = 0
        self._dirty = True

    def append(self, t: np.ndarray, values: np.ndarray) -> None:
        """t (M,) [s], values (M, n_channels)."""
        m = len(t)
        if m == 0:
            return
        if m >= self._capacity:
            t, values, m = t[-self._capacity:], values[-self._capacity:], self._capacity
        if self._count + m > self._capacity:  # drop the oldest, keep the buffer contiguous
            keep = self._capacity - m
            self._t[:keep] = self._t[self._count - keep:self._count]
            self._values[:keep] = self._values[self._count - keep:self._count]
            self._count = keep
        self._t[self._count:self._count + m] = t
        self._values[self._count:self._count + m] = values
        self._count += m
        self._dirty = True

    def redraw(self) -> None:
        if not self._dirty:
            return
        self._dirty = False
        if self._count == 0:
            for curve in self.curves:
                curve.setData([], [])
            return
        t = self._t[:self._count]
        start = int(np.searchsorted(t, t[-1] - self.window_s))
        stride = max(1, (self._count - start) // self.MAX_POINTS)
        # Strides counted back from the newest sample, so the picture does not shimmer as data arrives.
        picked = np.arange(self._count - 1, start - 1, -stride)[::-1]
        x = t[picked] - t[-1] if self.live else t[picked]
        values = self._values[picked]
        for i, curve in enumerate(self.curves):
            curve.setData(x, values[:, i])
        if self.live:
            self._follow_values(float(values.min()), float(values.max()))

    def _follow_values(self, low: float, high: float) -> None:
        """Rescale the values' axis only when the data leaves it or shrinks to a third of it.

        Autoscaling on every frame would re-render the axis on every frame.
        """
        span = max(high - low, 1e-6)
        current = self._y_range
        if current is not None and current[0] <= low and high <= current[1] and (current[1] - current[0]) < 3 * span + 1e-3:
            return
        margin = 0.15 * span + 1e-3
        self._y_range = (low - margin, high + margin)
        self.plot.setYRange(*self._y_range, padding=0)
