"""The peer a Python user would write: python-control, Padé(10) delays, forced_response.

It builds the MSP + PI-PD loop of docs/structures.md §3 from blocks with
``control.interconnect`` for each candidate's gains and integrates it over the
horizon, then computes the same F = w1·IAE + w2·∫|u|. The derivative is filtered
(python-control cannot simulate an improper Kd·s), so deadtime is run with
``derivative="filtered"`` for the comparison.
"""

from __future__ import annotations

import numpy as np


def peer_cost(gains: tuple[float, ...], *, theta: float = 5.0, n_filter: float = 100.0,
              t_final: float = 100.0, dt: float = 0.01, d_amp: float = 0.1,
              t_d: float = 50.0, order: int = 10, w1: float = 1.0, w2: float = 1.0) -> float:
    import control

    kp1, ki, kd, kp2, kc1, kc2 = gains
    s = control.tf("s")
    g = control.tf([1.0], [1.0, 3.0, 3.0, 1.0])
    pade = control.tf(*control.pade(theta, order))
    blocks = [
        control.tf2ss(g * pade, inputs="v", outputs="y", name="plant"),
        control.tf2ss(g, inputs="u1", outputs="ym", name="model"),
        control.tf2ss(g * pade, inputs="u1", outputs="ymd", name="delayed_model"),
        control.tf2ss(kp1 + ki / s, inputs="e", outputs="upi", name="pi"),
        control.tf2ss(kp2 + kd * s / (1 + s / n_filter), inputs="yf", outputs="upd", name="pd"),
        control.summing_junction(inputs=["u", "d"], output="v", name="sum_v"),
        control.summing_junction(inputs=["y", "ym", "-ymd"], output="yf", name="sum_yf"),
        control.summing_junction(inputs=["r", "-yf"], output="e", name="sum_e"),
        control.summing_junction(inputs=["y", "-ymd"], output="e2", name="sum_e2"),
        control.ss([], [], [], [[1.0, -1.0, -kc1]], inputs=["upi", "upd", "ym"],
                   outputs=["u1"], name="sum_u1"),
        control.ss([], [], [], [[1.0, -kc2]], inputs=["u1", "e2"], outputs=["u"],
                   name="sum_u"),
    ]
    loop = control.interconnect(blocks, inplist=["r", "d"], outlist=["y", "u"])
    t = np.arange(round(t_final / dt) + 1) * dt
    r = np.ones_like(t)
    d = np.where(t >= t_d - 1e-9, d_amp, 0.0)
    y, u = control.forced_response(loop, T=t, U=np.vstack([r, d])).outputs
    iae = float(np.trapezoid(np.abs(r - y), t))
    iau = float(np.sum(np.abs(u[:-1])) * dt)
    return w1 * iae + w2 * iau
