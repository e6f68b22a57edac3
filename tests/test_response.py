"""Response: shapes, the DataFrame view, and the figure."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from deadtime import G2, PIPD, ModifiedSmithPredictor, Scenario, simulate


def test_shapes_and_nan_after_divergence() -> None:
    sc = Scenario(t_final=60.0)
    gains = np.array([[0.3, 0.08, 0.5, 0.1], [6.8, 0.54, 19.4, 1.2]])  # stable, diverging
    response = simulate(G2, PIPD(), gains, sc)
    assert response.t.shape == (6001,)
    assert response.y.shape == response.u.shape == response.e.shape == (2, 6001)
    assert list(response.diverged) == [False, True]
    assert np.all(np.isfinite(response.y[0]))
    assert np.isnan(response.y[1, -1]) and np.isfinite(response.y[1, 0])
    np.testing.assert_array_equal(response.e, response.r[None, :] - response.y)


def test_to_frame_has_one_row_per_sample_and_candidate() -> None:
    pd = pytest.importorskip("pandas")
    gains = np.array([[6.8, 0.54, 19.4, 1.2, 0.5, 0.0], [5.2, 0.3, 14.7, 0.8, 0.0, 0.2]])
    response = simulate(G2, ModifiedSmithPredictor(), gains, Scenario(t_final=10.0))
    frame = response.to_frame()
    assert isinstance(frame, pd.DataFrame)
    assert list(frame.columns) == ["candidate", "t", "r", "y", "u", "e"]
    assert len(frame) == 2 * 1001
    np.testing.assert_array_equal(frame[frame.candidate == 1].y.to_numpy(), response.y[1])


def test_plot_draws_output_and_control() -> None:
    gains = {"Kp1": 6.8, "Ki": 0.54, "Kd": 19.4, "Kp2": 1.2, "Kc1": 0.5, "Kc2": 0.0}
    response = simulate(G2, ModifiedSmithPredictor(), gains, Scenario(t_final=20.0))
    fig = response.plot()
    ax_y, ax_u = fig.axes
    assert len(ax_y.lines) == 2  # reference and output
    np.testing.assert_array_equal(ax_y.lines[1].get_ydata(), response.y[0])
    np.testing.assert_array_equal(ax_u.lines[0].get_ydata(), response.u[0])
    import matplotlib.pyplot as plt

    plt.close(fig)
