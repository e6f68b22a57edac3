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
BLOCK = 32
# Below this many candidates the lane-by-lane kernel is faster (less loop overhead);
# both kernels evaluate the same expressions in the same order, so a candidate's
# result does not depend on which one ran it (tested to the last bit).
MIN_VECTOR = 6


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
        nb = min(BLOCK, n - start)
        if nb >= MIN_VECTOR:
            _run_block(
                start, nb, law,
                p_phi, p_g0, p_g1, p_c, p_ca, p_cb, p_m, p_frac,
                predictor, m_phi, m_g, m_g0, m_g1, m_c, m_ca, m_cb, m_m, m_frac,
                ideal, filter_n,
                dt, n_steps, r_amp, k_ref, d_amp, k_dist, u_min, u_max, bound, noise,
                k_window_end, acc, div_step, trace_y, trace_u,
            )
        else:
            _run_block_lanes(
                start, nb, law,
                p_phi, p_g0, p_g1, p_c, p_ca, p_cb, p_m, p_frac,
                predictor, m_phi, m_g, m_g0, m_g1, m_c, m_ca, m_cb, m_m, m_frac,
                ideal, filter_n,
                dt, n_steps, r_amp, k_ref, d_amp, k_dist, u_min, u_max, bound, noise,
                k_window_end, acc, div_step, trace_y, trace_u,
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
    # Layout: states are (order, lane), so every inner loop runs over the lanes of
    # the block with no branch that depends on the lane: the compiler vectorizes
    # them. Step-level choices (delay read slots, derivative mode) are hoisted.
    nx = p_phi.shape[0]
    nm = m_phi.shape[0]
    trace = trace_y.shape[1] > 0
    has_noise = noise.shape[0] > 0
    tv = p_m.shape[0] > 1  # time-varying plant delay: Γ0, Γ1, m change per step
    xp = np.zeros((nx, nb))
    xp_next = np.zeros((nx, nb))
    xm = np.zeros((nm, nb))
    xm_next = np.zeros((nm, nb))
    xmd = np.zeros((nm, nb))
    xmd_next = np.zeros((nm, nb))
    # Ring buffers of length m + 2 hold v_{k-m-1} .. v_k; unwritten slots are zero
    # (the loop is at rest before t = 0).
    p_len = np.max(p_m) + 2
    m_len = m_m + 2
    vbuf = np.zeros((p_len, nb))  # plant input history v = u + d
    wbuf = np.zeros((m_len, nb))  # model input history u1
    kpr = law[start:start + nb, 0].copy()
    kpy = law[start:start + nb, 1].copy()
    ki = law[start:start + nb, 2].copy()
    kd = law[start:start + nb, 3].copy()
    kc1 = law[start:start + nb, 4].copy()
    kc2 = law[start:start + nb, 5].copy()
    cw = law[start:start + nb, 6].copy()
    integ = np.zeros(nb)
    xf = np.zeros(nb)
    s_iae = np.zeros(nb)
    s_ise = np.zeros(nb)
    s_itae = np.zeros(nb)
    s_itse = np.zeros(nb)
    s_iau = np.zeros(nb)
    s_isu = np.zeros(nb)
    peak = np.full(nb, -np.inf)
    t10 = np.full(nb, np.nan)
    t90 = np.full(nb, np.nan)
    t_out = np.full(nb, np.nan)
    yn_prev = np.zeros(nb)
    active = np.ones(nb, dtype=np.bool_)
    y = np.zeros(nb)
    dq = np.zeros(nb)
    ym = np.zeros(nb)
    ymd = np.zeros(nb)
    qm = np.zeros(nb)
    u = np.zeros(nb)
    u1e = np.zeros(nb)
    m_now = (m_m == 0) and not m_frac
    pred = 1.0 if predictor else 0.0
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
            d_lag = 1.0 + kd[j] * beta
            d_now = 1.0 + kd[j] * (beta + p_cb)
            inv_lag[j] = 1.0 / d_lag if abs(d_lag) >= 1e-12 else np.nan
            inv_now[j] = 1.0 / d_now if abs(d_now) >= 1e-12 else np.nan
    # model-delay read weights (constant): the delayed model's input seen at t_k
    cm1 = m_cb if m_frac else 0.0
    cm0 = m_cb if (not m_frac and not m_now) else 0.0
    pw = 0
    mw = 0
    n_active = nb

    for k in range(n_steps + 1):
        t = k * dt
        r = r_amp if k >= k_ref else 0.0
        d = d_amp if k >= k_dist else 0.0
        nse = noise[k] if has_noise else 0.0
        w = 0.5 if (k == 0 or k == n_steps) else 1.0
        last = k == n_steps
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
        c_now = p_cb if p_now else 0.0
        c1 = p_cb if p_frac_k else 0.0
        c0 = p_cb if (not p_frac_k and not p_now) else 0.0
        inv = inv_now if p_now else inv_lag

        # outputs of plant and models
        for j in range(nb):
            y[j] = 0.0
            dq[j] = 0.0
        for a in range(nx):
            ca = p_c[a]
            cq = p_ca[a]
            for j in range(nb):
                y[j] += ca * xp[a, j]
                dq[j] += cq * xp[a, j]
        if predictor:
            for j in range(nb):
                ym[j] = 0.0
                ymd[j] = 0.0
                qm[j] = 0.0
            for a in range(nm):
                ca = m_c[a]
                cq = m_ca[a]
                for j in range(nb):
                    ym[j] += ca * xm[a, j]
                    ymd[j] += ca * xmd[a, j]
                    qm[j] += cq * (xm[a, j] - xmd[a, j])

        # the law, its limits, the costs: one pass over the lanes
        for j in range(nb):
            ymeas = y[j] + nse
            yf = ymeas + ym[j] - ymd[j]
            e = r - yf
            e2 = pred * (ymeas - ymd[j])
            base = kpr[j] * r - kpy[j] * yf + ki[j] * integ[j] - kc1[j] * ym[j]
            if ideal:
                q = (dq[j] + c_now * (d - kc2[j] * e2) + c1 * vbuf[p_read1, j]
                     + c0 * vbuf[p_read0, j]
                     + pred * (qm[j] - cm1 * wbuf[m_read1, j] - cm0 * wbuf[m_read0, j]))
                u1 = (base - kd[j] * q) * inv[j]
            else:
                z = cw[j] * r - yf
                xf[j] = (xf[j] + ndt * z) / (1.0 + ndt)
                u1 = base + kd[j] * filter_n * (z - xf[j])
            v_unsat = u1 - kc2[j] * e2
            uj = min(max(v_unsat, u_min), u_max)
            excess = v_unsat - uj
            u[j] = uj
            u1e[j] = u1 - excess  # the model sees what the plant is really driven by
            ok = active[j] and abs(y[j]) <= bound and abs(uj) <= bound  # False on NaN
            et = r - y[j]
            ae = abs(et)
            s_iae[j] += w * ae if ok else 0.0
            s_ise[j] += w * et * et if ok else 0.0
            s_itae[j] += w * t * ae if ok else 0.0
            s_itse[j] += w * t * et * et if ok else 0.0
            if not last:
                s_iau[j] += abs(uj) if ok else 0.0
                s_isu[j] += uj * uj if ok else 0.0
            clamp = excess != 0.0 and ki[j] * e * excess > 0.0
            integ[j] += 0.0 if clamp else dt * e
            vbuf[pw, j] = uj + d
            wbuf[mw, j] = u1e[j]

        # lanes that just left the bound: record where, then ignore them
        for j in range(nb):
            if active[j] and not (abs(y[j]) <= bound and abs(u[j]) <= bound):
                active[j] = False
                div_step[start + j] = k
                n_active -= 1
        if trace:
            for j in range(nb):
                if active[j]:
                    trace_y[start + j, k] = y[j]
                    trace_u[start + j, k] = u[j]
        if r_abs > 0.0 and k_ref <= k < k_window_end:
            for j in range(nb):
                if not active[j]:
                    continue
                yn = sign * y[j] / r_abs
                if yn > peak[j]:
                    peak[j] = yn
                if np.isnan(t10[j]) and yn >= 0.1:
                    t10[j] = t - dt * (yn - 0.1) / (yn - yn_prev[j]) if k > k_ref else t
                if np.isnan(t90[j]) and yn >= 0.9:
                    t90[j] = t - dt * (yn - 0.9) / (yn - yn_prev[j]) if k > k_ref else t
                if abs(yn - 1.0) > 0.02:
                    t_out[j] = t
                yn_prev[j] = yn
        if last or n_active == 0:
            break

        # advance plant, model and delayed model exactly over [t_k, t_k+1)
        for a in range(nx):
            g0 = p_g0[g, a]
            g1 = p_g1[g, a]
            for j in range(nb):
                xp_next[a, j] = g0 * vbuf[p_read0, j] + g1 * vbuf[p_read1, j]
            for b in range(nx):
                f = p_phi[a, b]
                for j in range(nb):
                    xp_next[a, j] += f * xp[b, j]
        xp, xp_next = xp_next, xp
        if predictor:
            for a in range(nm):
                ga = m_g[a]
                g0 = m_g0[a]
                g1 = m_g1[a]
                for j in range(nb):
                    xm_next[a, j] = ga * u1e[j]
                    xmd_next[a, j] = g0 * wbuf[m_read0, j] + g1 * wbuf[m_read1, j]
                for b in range(nm):
                    f = m_phi[a, b]
                    for j in range(nb):
                        xm_next[a, j] += f * xm[b, j]
                        xmd_next[a, j] += f * xmd[b, j]
            xm, xm_next = xm_next, xm
            xmd, xmd_next = xmd_next, xmd
        pw = _wrap(pw + 1, p_len)
        mw = _wrap(mw + 1, m_len)

    for j in range(nb):
        row = start + j
        acc[row, 0] = s_iae[j] * dt
        acc[row, 1] = s_ise[j] * dt
        acc[row, 2] = s_itae[j] * dt
        acc[row, 3] = s_itse[j] * dt
        acc[row, 4] = s_iau[j] * dt
        acc[row, 5] = s_isu[j] * dt
        acc[row, PEAK] = peak[j]
        acc[row, T10] = t10[j]
        acc[row, T90] = t90[j]
        acc[row, T_OUT] = t_out[j]


@njit(cache=True, fastmath={"contract"})
def _run_block_lanes(  # type: ignore[no-untyped-def]
    start, nb, law,
    p_phi, p_g0, p_g1, p_c, p_ca, p_cb, p_m, p_frac,
    predictor, m_phi, m_g, m_g0, m_g1, m_c, m_ca, m_cb, m_m, m_frac,
    ideal, filter_n,
    dt, n_steps, r_amp, k_ref, d_amp, k_dist, u_min, u_max, bound, noise, k_window_end,
    acc, div_step, trace_y, trace_u,
):
    # One lane at a time within each step: for blocks too small to vectorize.
    # Every expression is the vector kernel's, in the same order. The set-up is
    # written out again on purpose: the vector kernel needs its lane arrays as
    # separate allocations made in its own body: views of one table, or arrays
    # returned by a helper, may alias as far as the compiler knows, and it then
    # stops vectorizing (measured 27.7 and 28.0 vs 20.5 ns per step).
    nx = p_phi.shape[0]
    nm = m_phi.shape[0]
    trace = trace_y.shape[1] > 0
    has_noise = noise.shape[0] > 0
    tv = p_m.shape[0] > 1  # time-varying plant delay: Γ0, Γ1, m change per step
    xp = np.zeros((nx, nb))
    xp_next = np.zeros((nx, nb))
    xm = np.zeros((nm, nb))
    xm_next = np.zeros((nm, nb))
    xmd = np.zeros((nm, nb))
    xmd_next = np.zeros((nm, nb))
    # Ring buffers of length m + 2 hold v_{k-m-1} .. v_k; unwritten slots are zero
    # (the loop is at rest before t = 0).
    p_len = np.max(p_m) + 2
    m_len = m_m + 2
    vbuf = np.zeros((p_len, nb))  # plant input history v = u + d
    wbuf = np.zeros((m_len, nb))  # model input history u1
    kpr = law[start:start + nb, 0].copy()
    kpy = law[start:start + nb, 1].copy()
    ki = law[start:start + nb, 2].copy()
    kd = law[start:start + nb, 3].copy()
    kc1 = law[start:start + nb, 4].copy()
    kc2 = law[start:start + nb, 5].copy()
    cw = law[start:start + nb, 6].copy()
    integ = np.zeros(nb)
    xf = np.zeros(nb)
    s_iae = np.zeros(nb)
    s_ise = np.zeros(nb)
    s_itae = np.zeros(nb)
    s_itse = np.zeros(nb)
    s_iau = np.zeros(nb)
    s_isu = np.zeros(nb)
    peak = np.full(nb, -np.inf)
    t10 = np.full(nb, np.nan)
    t90 = np.full(nb, np.nan)
    t_out = np.full(nb, np.nan)
    yn_prev = np.zeros(nb)
    active = np.ones(nb, dtype=np.bool_)
    m_now = (m_m == 0) and not m_frac
    pred = 1.0 if predictor else 0.0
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
            d_lag = 1.0 + kd[j] * beta
            d_now = 1.0 + kd[j] * (beta + p_cb)
            inv_lag[j] = 1.0 / d_lag if abs(d_lag) >= 1e-12 else np.nan
            inv_now[j] = 1.0 / d_now if abs(d_now) >= 1e-12 else np.nan
    # model-delay read weights (constant): the delayed model's input seen at t_k
    cm1 = m_cb if m_frac else 0.0
    cm0 = m_cb if (not m_frac and not m_now) else 0.0
    pw = 0
    mw = 0
    n_active = nb

    for k in range(n_steps + 1):
        t = k * dt
        r = r_amp if k >= k_ref else 0.0
        d = d_amp if k >= k_dist else 0.0
        nse = noise[k] if has_noise else 0.0
        w = 0.5 if (k == 0 or k == n_steps) else 1.0
        last = k == n_steps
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
        c_now = p_cb if p_now else 0.0
        c1 = p_cb if p_frac_k else 0.0
        c0 = p_cb if (not p_frac_k and not p_now) else 0.0
        inv = inv_now if p_now else inv_lag

        for j in range(nb):
            if not active[j]:
                continue
            yj = 0.0
            dqj = 0.0
            for a in range(nx):
                yj += p_c[a] * xp[a, j]
                dqj += p_ca[a] * xp[a, j]
            ymj = 0.0
            ymdj = 0.0
            qmj = 0.0
            if predictor:
                for a in range(nm):
                    ymj += m_c[a] * xm[a, j]
                    ymdj += m_c[a] * xmd[a, j]
                    qmj += m_ca[a] * (xm[a, j] - xmd[a, j])
            ymeas = yj + nse
            yf = ymeas + ymj - ymdj
            e = r - yf
            e2 = pred * (ymeas - ymdj)
            base = kpr[j] * r - kpy[j] * yf + ki[j] * integ[j] - kc1[j] * ymj
            if ideal:
                q = (dqj + c_now * (d - kc2[j] * e2) + c1 * vbuf[p_read1, j]
                     + c0 * vbuf[p_read0, j]
                     + pred * (qmj - cm1 * wbuf[m_read1, j] - cm0 * wbuf[m_read0, j]))
                u1 = (base - kd[j] * q) * inv[j]
            else:
                z = cw[j] * r - yf
                xf[j] = (xf[j] + ndt * z) / (1.0 + ndt)
                u1 = base + kd[j] * filter_n * (z - xf[j])
            v_unsat = u1 - kc2[j] * e2
            uj = min(max(v_unsat, u_min), u_max)
            excess = v_unsat - uj
            u1e_j = u1 - excess
            if not (abs(yj) <= bound and abs(uj) <= bound):  # also catches NaN
                active[j] = False
                div_step[start + j] = k
                n_active -= 1
                continue
            et = r - yj
            ae = abs(et)
            s_iae[j] += w * ae
            s_ise[j] += w * et * et
            s_itae[j] += w * t * ae
            s_itse[j] += w * t * et * et
            if not last:
                s_iau[j] += abs(uj)
                s_isu[j] += uj * uj
            clamp = excess != 0.0 and ki[j] * e * excess > 0.0
            integ[j] += 0.0 if clamp else dt * e
            vbuf[pw, j] = uj + d
            wbuf[mw, j] = u1e_j
            if trace:
                trace_y[start + j, k] = yj
                trace_u[start + j, k] = uj
            if r_abs > 0.0 and k_ref <= k < k_window_end:
                yn = sign * yj / r_abs
                if yn > peak[j]:
                    peak[j] = yn
                if np.isnan(t10[j]) and yn >= 0.1:
                    t10[j] = t - dt * (yn - 0.1) / (yn - yn_prev[j]) if k > k_ref else t
                if np.isnan(t90[j]) and yn >= 0.9:
                    t90[j] = t - dt * (yn - 0.9) / (yn - yn_prev[j]) if k > k_ref else t
                if abs(yn - 1.0) > 0.02:
                    t_out[j] = t
                yn_prev[j] = yn
            if last:
                continue
            # advance this lane exactly over [t_k, t_k+1)
            v0 = vbuf[p_read0, j]
            v1 = vbuf[p_read1, j]
            for a in range(nx):
                sa = p_g0[g, a] * v0 + p_g1[g, a] * v1
                for b in range(nx):
                    sa += p_phi[a, b] * xp[b, j]
                xp_next[a, j] = sa
            for a in range(nx):
                xp[a, j] = xp_next[a, j]
            if predictor:
                w0 = wbuf[m_read0, j]
                w1 = wbuf[m_read1, j]
                for a in range(nm):
                    sm = m_g[a] * u1e_j
                    sd = m_g0[a] * w0 + m_g1[a] * w1
                    for b in range(nm):
                        sm += m_phi[a, b] * xm[b, j]
                        sd += m_phi[a, b] * xmd[b, j]
                    xm_next[a, j] = sm
                    xmd_next[a, j] = sd
                for a in range(nm):
                    xm[a, j] = xm_next[a, j]
                    xmd[a, j] = xmd_next[a, j]
        if last or n_active == 0:
            break

        pw = _wrap(pw + 1, p_len)
        mw = _wrap(mw + 1, m_len)

    for j in range(nb):
        row = start + j
        acc[row, 0] = s_iae[j] * dt
        acc[row, 1] = s_ise[j] * dt
        acc[row, 2] = s_itae[j] * dt
        acc[row, 3] = s_itse[j] * dt
        acc[row, 4] = s_iau[j] * dt
        acc[row, 5] = s_isu[j] * dt
        acc[row, PEAK] = peak[j]
        acc[row, T10] = t10[j]
        acc[row, T90] = t90[j]
        acc[row, T_OUT] = t_out[j]
