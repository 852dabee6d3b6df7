"""The plots' shared style: the legend sits under the time axis, never over the data."""

from __future__ import annotations

import numpy as np

from kinteach_gui.ui.plots import make_plot, pen


def test_the_legend_lies_outside_the_data_area(qtbot) -> None:
    plot = make_plot("Planned joints", "q", "rad")
    qtbot.addWidget(plot)
    t = np.linspace(0.0, 9.0, 200)
    for i in range(6):
        plot.plot(t, np.sin(t + i), pen=pen(i), name=f"wrist_{i}_joint")
    plot.resize(770, 240)
    plot.show()
    item = plot.getPlotItem()
    legend, data = item.legend, item.getViewBox()
    qtbot.waitUntil(lambda: legend.sceneBoundingRect().width() > 300)
    assert len(legend.items) == 6
    assert [label.text for _, label in legend.items] == [f"wrist {i}" for i in range(6)]  # as people say them
    legend_rect, data_rect = legend.sceneBoundingRect(), data.sceneBoundingRect()
    assert legend_rect.height() > 5 and 300 < legend_rect.width() <= data_rect.width()  # shown, in one row
    assert not legend_rect.intersects(data_rect) and legend_rect.top() >= data_rect.bottom()
