"""The compiled batch kernel: one sampled-data closed loop per candidate, costs accumulated inline.

Semantics (STRUCTURES.md §5), per sample t_k = k·dt, k = 0..K:

1. Read y_k = C x_k (plus measurement noise), the model outputs ym_k, ymd_k.
2. Compute the law (see ``deadtime.structures.base``); the controller output is
   held over [t_k, t_{k+1}) (ZOH).
3. Ideal derivative: dy/dt = CA x + CB·v(t_k − θ), exact from the state, with
   v read from the held-input history; when the current input enters (zero
   delay, relative degree one) the law is solved algebraically for u1.
   Filtered derivative: D(s) = s/(1 + s/N) by backward Euler, which tends to
   the backward difference as N → ∞ and is stable for every N·dt.
4. Integrator: forward Euler, I_{k+1} = I_k + dt·e_k; with actuator limits it
   is clamped (not integrated) while saturated in the direction of e.
5. Plant and models advance exactly for the held input, with the fractional
   delay split Γ0/Γ1 (see ``discretize``).

Costs use the true (noise-free) error e = r − y: the trapezoid rule on the
samples for ∫|e|, ∫e², ∫t|e|, ∫t e², and the exact integral of the held input
for ∫|u|, ∫u². A candidate whose |y| or |u| exceeds the bound (or turns
non-finite) stops; its step index is returned so the cost layer can grade it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Columns of the accumulator matrix returned by ``run_batch``.
ACC_COLUMNS = ("iae", "ise", "itae", "itse", "iau", "isu", "peak", "t10", "t90", "t_out")
IAE, ISE, ITAE, ITSE, IAU, ISU, PEAK, T10, T90, T_OUT = range(len(ACC_COLUMNS))

# Candidates simulated side by side. Each sample step is a chain of dependent
# floating-point operations, so one candidate at a time is latency-bound;
# interleaving a block of independent candidates keeps the FPU busy.
BLOCK = 16


@njit(cache=True)
def _wrap(i, length):  # type: ignore[no-untyped-def]
    """i mod length for 0 <= i < 2·length, without an integer division."""
    return i - length if i >= length else i


@njit(cache=True)
def run_batch(  # type: ignore[no-untyped-def]
    law,
    # plant: Φ, Γ0, Γ1, C, CA, CB, m, fractional; Γ0, Γ1, m, fractional per step
    # (S = K + 1 rows for a time-varying delay) or constant (S = 1)
    p_phi, p_g0, p_g1, p_c, p_ca, p_cb, p_m, p_frac,
    # model: Φ, Γ (delay-free), Γ0, Γ1 (delayed), C, CA, CB, m, fractional
    predictor, m_phi, m_g, m_g0, m_g1, m_c, m_ca, m_cb, m_m, m_frac,
    # controller options
    ideal, filter_n,
    # scenario
    dt, n_steps, r_amp, k_ref, d_amp, k_dist, u_min, u_max, bound, noise, k_window_end,
    # outputs
    acc, div_step, trace_y, trace_u,
):
    n = law.shape[0]
    for start in range(0, n, BLOCK):
        _run_block(
            start, min(BLOCK, n - start), law,
            p_phi, p_g0, p_g1, p_c, p_ca, p_cb, p_m, p_frac,
            predictor, m_phi, m_g, m_g0, m_g1, m_c, m_ca, m_cb, m_m, m_frac,
            ideal, filter_n,
            dt, n_steps, r_amp, k_ref, d_amp, k_dist, u_min, u_max, bound, noise, k_window_end,
            acc, div_step, trace_y, trace_u,
        )


@njit(cache=True, fastmath={"contract"})
def _run_block(  # type: ignore[no-untyped-def]
    start, nb, law,
    p_phi, p_g0, p_g1, p_c, p_ca, p_cb, p_m, p_frac,
    predictor, m_phi, m_g, m_g0, m_g1, m_c, m_ca, m_cb, m_m, m_frac,
    ideal, filter_n,
    dt, n_steps, r_amp, k_ref, d_amp, k_dist, u_min, u_max, bound, noise, k_window_end,
    acc, div_step, trace_y, trace_u,
):
    nx = p_phi.shape[0]
    nm = m_phi.shape[0]
    trace = trace_y.shape[1] > 0
    has_noise = noise.shape[0] > 0
    # Per-candidate state, one row per candidate of the block.
    xp = np.zeros((nb, nx))
    xm = np.zeros((nb, nm))
    xmd = np.zeros((nb, nm))
    tmp = np.zeros(max(nx, nm))
    tmpd = np.zeros(nm)
    # Ring buffers of length m + 2 hold v_{k-m-1} .. v_k. With the write slot
    # of v_k at w, v_{k-m} sits at w + 2 and v_{k-m-1} at w + 1 (mod length).
    # Slots not yet written are zero: the loop is at rest before t = 0.
    tv = p_m.shape[0] > 1  # time-varying plant delay: Γ0, Γ1, m change per step
    p_len = np.max(p_m) + 2
    m_len = m_m + 2
    vbuf = np.zeros((p_len, nb))  # plant input history v = u + d
    wbuf = np.zeros((m_len, nb))  # model input history u1
    integ = np.zeros(nb)
    xf = np.zeros(nb)
    sums = np.zeros((nb, 6))
    peak = np.full(nb, -np.inf)
    t10 = np.full(nb, np.nan)
    t90 = np.full(nb, np.nan)
    t_out = np.full(nb, np.nan)
    yn_prev = np.zeros(nb)
    active = np.ones(nb, dtype=np.bool_)
    n_active = nb
    m_now = (m_m == 0) and not m_frac
    ndt = filter_n * dt
    sign = 1.0 if r_amp >= 0.0 else -1.0
    r_abs = abs(r_amp)
    # Where the current u1 enters dyf/dt (zero plant or model delay with relative
    # degree one): the algebraic solve is one factor, with ("now") or without the
    # plant's current input. A singular law gives NaN, which the loop flags.
    beta = m_cb if (predictor and not m_now) else 0.0
    inv_lag = np.ones(nb)
    inv_now = np.ones(nb)
    for j in range(nb):
        div_step[start + j] = -1
        if ideal:
            kd_j = law[start + j, 3]
            d_lag = 1.0 + kd_j * beta
            d_now = 1.0 + kd_j * (beta + p_cb)
            inv_lag[j] = 1.0 / d_lag if abs(d_lag) >= 1e-12 else np.nan
            inv_now[j] = 1.0 / d_now if abs(d_now) >= 1e-12 else np.nan
    pw = 0
    mw = 0

    for k in range(n_steps + 1):
        t = k * dt
        r = r_amp if k >= k_ref else 0.0
        d = d_amp if k >= k_dist else 0.0
        nse = noise[k] if has_noise else 0.0
        w = 0.5 if (k == 0 or k == n_steps) else 1.0
        in_window = r_abs > 0.0 and k_ref <= k < k_window_end
        g = k if tv else 0
        m_k = p_m[g]
        p_frac_k = p_frac[g]
        p_now = m_k == 0 and not p_frac_k  # zero delay: the current input enters dy/dt
        p_read0 = pw - m_k  # slot of v_{k-m}
        if p_read0 < 0:
            p_read0 += p_len
        p_read1 = p_read0 - 1  # slot of v_{k-m-1}
        if p_read1 < 0:
            p_read1 += p_len
        m_read0 = _wrap(mw + 2, m_len)
        m_read1 = _wrap(mw + 1, m_len)

        for j in range(nb):
            if not active[j]:
                continue
            row = start + j
            kpr = law[row, 0]
            kpy = law[row, 1]
            ki = law[row, 2]
            kd = law[row, 3]
            kc1 = law[row, 4]
            kc2 = law[row, 5]
            y = 0.0
            dq = 0.0
            for a in range(nx):
                y += p_c[a] * xp[j, a]
                dq += p_ca[a] * xp[j, a]
            ymeas = y + nse
            ym = 0.0
            ymd = 0.0
            if predictor:
                for a in range(nm):
                    ym += m_c[a] * xm[j, a]
                    ymd += m_c[a] * xmd[j, a]
            yf = ymeas + ym - ymd
            e = r - yf
            e2 = ymeas - ymd if predictor else 0.0
            base = kpr * r - kpy * yf + ki * integ[j] - kc1 * ym

            if ideal:
                # dyf/dt = q + beta·u1; u1 = base − kd·dyf/dt solved for u1
                q = dq
                if p_now:
                    q += p_cb * (d - kc2 * e2)
                elif p_frac_k:
                    q += p_cb * vbuf[p_read1, j]
                else:
                    q += p_cb * vbuf[p_read0, j]
                if predictor:
                    for a in range(nm):
                        q += m_ca[a] * (xm[j, a] - xmd[j, a])
                    if m_frac:
                        q -= m_cb * wbuf[m_read1, j]
                    elif not m_now:
                        q -= m_cb * wbuf[m_read0, j]
                u1 = (base - kd * q) * (inv_now[j] if p_now else inv_lag[j])
            else:
                z = law[row, 6] * r - yf
                xf[j] = (xf[j] + ndt * z) / (1.0 + ndt)
                u1 = base + kd * filter_n * (z - xf[j])

            v_unsat = u1 - kc2 * e2
            u = min(max(v_unsat, u_min), u_max)
            excess = v_unsat - u
            u1_eff = u1 - excess  # the model sees what the plant is really driven by

            if not (abs(y) <= bound and abs(u) <= bound):  # also catches NaN
                div_step[row] = k
                active[j] = False
                n_active -= 1
                continue

            if trace:
                trace_y[row, k] = y
                trace_u[row, k] = u

            et = r - y
            ae = abs(et)
            sums[j, 0] += w * ae
            sums[j, 1] += w * et * et
            sums[j, 2] += w * t * ae
            sums[j, 3] += w * t * et * et
            if k < n_steps:
                sums[j, 4] += abs(u)
                sums[j, 5] += u * u

            if in_window:
                yn = sign * y / r_abs
                if yn > peak[j]:
                    peak[j] = yn
                if np.isnan(t10[j]) and yn >= 0.1:
                    t10[j] = t - dt * (yn - 0.1) / (yn - yn_prev[j]) if k > k_ref else t
                if np.isnan(t90[j]) and yn >= 0.9:
                    t90[j] = t - dt * (yn - 0.9) / (yn - yn_prev[j]) if k > k_ref else t
                if abs(yn - 1.0) > 0.02:
                    t_out[j] = t
                yn_prev[j] = yn

            if k == n_steps:
                continue
            # Advance plant, model and delayed model exactly over [t_k, t_k+1).
            vbuf[pw, j] = u + d
            v0 = vbuf[p_read0, j]
            v1 = vbuf[p_read1, j]
            for a in range(nx):
                s = p_g0[g, a] * v0 + p_g1[g, a] * v1
                for b in range(nx):
                    s += p_phi[a, b] * xp[j, b]
                tmp[a] = s
            for a in range(nx):
                xp[j, a] = tmp[a]
            if predictor:
                wbuf[mw, j] = u1_eff
                w0 = wbuf[m_read0, j]
                w1 = wbuf[m_read1, j]
                for a in range(nm):
                    s = m_g[a] * u1_eff
                    sd = m_g0[a] * w0 + m_g1[a] * w1
                    for b in range(nm):
                        s += m_phi[a, b] * xm[j, b]
                        sd += m_phi[a, b] * xmd[j, b]
                    tmp[a] = s
                    tmpd[a] = sd
                for a in range(nm):
                    xm[j, a] = tmp[a]
                    xmd[j, a] = tmpd[a]
            if not (excess != 0.0 and ki * e * excess > 0.0):
                integ[j] += dt * e

        if n_active == 0:
            break
        pw = _wrap(pw + 1, p_len)
        mw = _wrap(mw + 1, m_len)

    for j in range(nb):
        row = start + j
        for c in range(6):
            acc[row, c] = sums[j, c] * dt
        acc[row, PEAK] = peak[j]
        acc[row, T10] = t10[j]
        acc[row, T90] = t90[j]
        acc[row, T_OUT] = t_out[j]
