"""Cross-check the kernel against python-control on delay-free sampled loops.

python-control discretizes the plant (ZOH) and closes the loop with the
controller's discrete transfer functions written here from the documented
rules (forward-Euler integrator, backward-Euler derivative filter, exact
output derivative). The kernel must produce the same samples.
"""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import PID, PIPD, Plant, Scenario, SmithPredictor, simulate

control = pytest.importorskip("control")

DT = 0.01


def _response(sys, t, u):
    return np.asarray(control.forced_response(sys, T=t, U=u).outputs).reshape(-1)


# Everything is kept in state-space form: products of discrete transfer
# functions with several poles near z = 1 lose ~1e-4 to polynomial round-off.
def _integrator():
    return control.ss(control.tf([DT], [1.0, -1.0], DT))


def test_filtered_pid_matches_python_control() -> None:
    kp, ki, kd, b, c, n = 1.2, 0.4, 0.6, 0.7, 0.5, 20.0
    plant = Plant((1.0,), (1.0, 3.0, 3.0, 1.0))
    gd = control.sample_system(control.ss(control.tf([1.0], [1.0, 3.0, 3.0, 1.0])), DT, "zoh")
    # backward Euler of s/(1 + s/N)
    deriv = control.ss(control.tf([n, -n], [1.0 + n * DT, -1.0], DT))
    c_y = kp + ki * _integrator() + kd * deriv
    c_r = kp * b + ki * _integrator() + kd * c * deriv
    t_y_r = control.feedback(gd, c_y) * c_r
    t_y_d = control.feedback(gd, c_y)

    scenario = Scenario(t_final=30.0, dt=DT, disturbance=0.2, disturbance_time=12.0)
    ours = simulate(plant, PID(b=b, c=c, filter_n=n), {"Kp": kp, "Ki": ki, "Kd": kd}, scenario)
    t = ours.t
    expected = _response(t_y_r, t, ours.r) + _response(t_y_d, t, ours.d)
    assert np.max(np.abs(ours.y[0] - expected)) <= 1e-6


def test_ideal_pipd_with_relative_degree_one_matches_python_control() -> None:
    # Relative degree one: dy/dt = CA x + CB u contains the current u, so the
    # law is an algebraic loop that the kernel solves; python-control's
    # feedback with a feed-through term solves it independently.
    kp1, ki, kd, kp2 = 2.0, 0.9, 0.3, 0.4
    num, den = [1.0, 2.0], [1.0, 4.0, 3.0]
    cont = control.tf2ss(control.tf(num, den))
    a, b, c = cont.A, cont.B, cont.C
    aug = control.ss(a, b, np.vstack([c, c @ a]), np.vstack([[[0.0]], c @ b]))
    pd = control.sample_system(aug, DT, "zoh")
    # K [y; dy] = (Kp1 + Kp2 + Ki·dt/(z−1))·y + Kd·dy, as a state space (ξ sums y·dt).
    k_row = control.ss([[1.0]], [[DT, 0.0]], [[ki]], [[kp1 + kp2, kd]], DT)
    closed = control.feedback(pd, k_row)  # w -> [y, dy], with u = w - K [y; dy]
    c_r = kp1 + ki * _integrator()
    t_y_r = closed[0, 0] * c_r

    scenario = Scenario(t_final=20.0, dt=DT, disturbance=0.0)
    ours = simulate(Plant(tuple(num), tuple(den)), PIPD(),
                    {"Kp1": kp1, "Ki": ki, "Kd": kd, "Kp2": kp2}, scenario)
    expected = _response(t_y_r, ours.t, ours.r)
    assert np.max(np.abs(ours.y[0] - expected)) <= 1e-6


def test_smith_predictor_without_delay_is_the_plain_loop() -> None:
    # θ = θm = 0: ym = ymd, so the predictor must reduce to plain PI feedback.
    kp, ki = 1.5, 0.7
    gd = control.sample_system(control.ss(control.tf([1.0], [1.0, 2.0, 1.0])), DT, "zoh")
    c_pi = kp + ki * _integrator()
    t_y_r = control.feedback(gd * c_pi, 1)
    scenario = Scenario(t_final=20.0, dt=DT, disturbance=0.0)
    ours = simulate(Plant((1.0,), (1.0, 2.0, 1.0)), SmithPredictor(controller="pi"),
                    {"Kp": kp, "Ki": ki}, scenario)
    expected = _response(t_y_r, ours.t, ours.r)
    assert np.max(np.abs(ours.y[0] - expected)) <= 1e-6
