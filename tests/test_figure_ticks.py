"""Log-axis tick labels: matplotlib's choice of ticks, one plain format for every label."""

from __future__ import annotations

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from deadtime.report.figures import log_y, plain_number


@pytest.mark.parametrize("value, text", [
    (100.0, "100"), (0.5, "0.5"), (5000.0, "5000"), (20_000.0, "2e4"), (1e5, "1e5"),
    (2e6, "2e6"),
    (1e-4, "1e-4"), (0.001, "0.001"), (0.0, "0"),
])
def test_a_tick_value_is_written_plainly(value: float, text: str) -> None:
    assert plain_number(value) == text


def test_a_log_axis_over_four_decades_labels_its_decades_in_one_format() -> None:
    # the study's box plots: F from ~100 (tuned) to ~1e6 (random search's divergent runs)
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot([0, 1], [95.0, 1.05e6])
    log_y(ax)
    fig.canvas.draw()
    low, high = ax.get_ylim()
    shown = {t.get_text() for t in ax.get_yticklabels() + ax.get_yticklabels(minor=True)
             if t.get_text() and low <= t.get_position()[1] <= high}
    assert shown == {"100", "1000", "1e4", "1e5", "1e6"}
