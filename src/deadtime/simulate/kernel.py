"""The compiled batch kernel: one sampled-data closed loop per candidate, costs accumulated inline.

Semantics (``docs/structures.md``, "Simulation semantics"), per sample t_k = k·dt, k = 0..K:

1. Read y_k = C x_k (plus measurement noise), the model outputs ym_k, ymd_k.
2. Compute the law (see ``deadtime.structures.base``); the controller output is
   held over [t_k, t_{k+1}) (ZOH).
3. Ideal derivative: dy/dt = CA x + CB·v(t_k − θ), exact from the state, with
   v read from the held-input history. Where the current controller output
   enters the derivative the law is solved algebraically for u1: through the
   plant when its delay is zero (and CB ≠ 0, relative degree one); inside a
   predictor also through the delay-free model, dym/dt = Cm(Am xm + Bm u1),
   whenever CmBm ≠ 0, except with a zero model delay, where the delayed model
   takes the same u1 and the two cancel in dyf/dt = dy/dt + dym/dt − dymd/dt.
   Filtered derivative: D(s) = s/(1 + s/N) by backward Euler, which tends to
   the backward difference as N → ∞ and is stable for every N·dt.
4. Integrator: forward Euler, I_{k+1} = I_k + dt·e_k; with actuator limits it
   is clamped (not integrated) while saturated in the direction of e.
5. Plant and models advance exactly for the held input, with the fractional
   delay split Γ0/Γ1 (see ``discretize``). In a filtered Smith predictor the
   prediction error e_k = y_k − ymd_k passes the filter Fr, discretized exactly
   for a held input: yf = ym + ef, ef_k = C_f·x_f + D_f·e_k, x_f ← Φ_f·x_f + Γ_f·e_k
   (a filter of order 0, Fr = 1, is the Smith predictor's yf = y + ym − ymd).
   On an unstable model whose poles Fr cancels the predictor is split
   (``stable_predictor``): yf = Fr·y + Gs·u + FIR − Hs·u(t − L), every part stable;
   "model" and "delayed model" are then two copies of diag(Gs, Hs), read through
   different C rows, and the FIR sums taps over the model input's history.

Costs use the true (noise-free) error e = r − y: the trapezoid rule on the
samples for ∫|e|, ∫e², ∫t|e|, ∫t e², and the exact integral of the held input
for ∫|u|, ∫u². A candidate whose |y| or |u| exceeds the bound (or turns
non-finite) stops; its step index is returned so the cost layer can grade it.
With thresholds (early abandoning), a candidate whose running cost exceeds its
threshold stops too: the optimizer would reject it whatever the rest of the
run, and its partial cost is a lower bound of the full one.

Layout (why it is fast): candidates are simulated in blocks of ``lanes`` side by
side, and one step of one candidate is a single pass of straight-line code over
a table ``S[row, lane]`` that holds every per-candidate quantity. The plant's, the
model's and the prediction filter's orders and the lane count are compile-time
constants (one specialization per combination, cached on disk), so the small
matrix products unroll and the lane loop is the innermost loop, which the
compiler vectorizes; everything else that varies between loops and calls — a
predictor or not, split or not, the derivative's form, which outputs beyond IAE
and ∫|u| a call needs (``batch.switches``) — is a run-time value the step branches
on or selects with, the same branch for every lane of a call. Each lane reads its
plant delay (Γ0, Γ1, whole samples m) from its own rows of ``S``, so the lanes of
one block may differ in the true delay (a robust cost's scenarios of one candidate,
``DelayLanes``); the rows are filled once per block, and per step only for lanes
whose delay varies in time. Coefficients are tuples (values, not memory; Φ only up
to order 9, see ``batch.matrix_coefficients``) and every memory access in the lane
loop is to ``S`` at a constant row, so nothing may alias and no run-time alias
checks are needed; every load is unconditional and the derivative form is a
select, so the loop if-converts. Delay histories are copied in and out of ``S``
once per step.

No fast-math flags, not even FMA contraction: every operation rounds as written,
so the vector code and the one-lane code agree to the last bit and a candidate's
result is the same alone or in any batch (with contraction the compiler fuses
different products in vector and scalar code). It also keeps the delayed model
of an integer model delay equal to the model's own past, so with a perfect model
an unstable plant's modes cancel in y − ymd exactly.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np
from numba import literally, njit  # type: ignore[attr-defined]

# Columns of the accumulator matrix the kernel fills (``batch.run_batch``).
ACC_COLUMNS = ("iae", "ise", "itae", "itse", "iau", "isu", "peak", "t10", "t90", "t_out")
IAE, ISE, ITAE, ITSE, IAU, ISU, PEAK, T10, T90, T_OUT = range(len(ACC_COLUMNS))
# What a call may skip: the integrals other than IAE and ∫|u| (the seed paper's F
# needs only those two) and the step-response figures over the window. Each group
# is a run-time switch (``batch.switches``); the columns of a skipped group are NaN.
# A cost-only step is cheaper (benchmarks/README.md, design note 8), and what it
# computes it computes with the same operations in the same order, so to the last
# bit what a full call gives.
MOMENT_COLUMNS = (ISE, ITAE, ITSE, ISU)
WINDOW_COLUMNS = (PEAK, T10, T90, T_OUT)

# Lanes of a block for the bulk of a batch. Eight keeps a block's delay history
# small enough to stay in cache for long delays (10^4 samples: 640 kB) and costs
# little over wider blocks (design note 1).
VECTOR_LANES = 8
# The rest of a batch (n mod 8) runs one lane at a time when it has at most this
# many candidates, else in a padded block of eight (one lane is latency-bound: two
# single lanes cost about one padded block, design note 6). A loop's two
# specializations are these two lane counts.
SCALAR_TAIL = 2

# The state update unrolls into the lane loop only within LLVM's unroll budget:
# orders UNROLL_ORDER + 1 to TUPLE_MAX_ORDER (6–9) are compiled with a larger one
# (many times faster, design note 4); not orders up to UNROLL_ORDER, where the
# larger one makes slower code, nor orders above
# TUPLE_MAX_ORDER, whose Φ is an array and whose loops stay rolled. The option is
# global to LLVM: set for the compile, then put back to the -O3 value (another
# thread compiling meanwhile would only get differently unrolled code, never
# different results).
UNROLL_ORDER = 5
UNROLL_THRESHOLD, O3_UNROLL_THRESHOLD = 2000, 300
# Up to this order Φ reaches the kernel as a tuple (see ``batch.matrix_coefficients``).
TUPLE_MAX_ORDER = 9

# Rows of the lane table S (one column per lane): gains, law and cost state,
# the step's outputs and delay-history values; the states follow from STATES.
(KPR, KPY, KI, KD, KC1, KC2, CW, INV_LAG, INV_NOW, INTEG, XF,
 S_IAE, S_ISE, S_ITAE, S_ITSE, S_IAU, S_ISU, PEAK_ROW, T10_ROW, T90_ROW, T_OUT_ROW,
 YN_PREV, ACTIVE, DIV, Y, U, V0, V1, W0, W1, V_NEW, W_NEW, STATES) = range(33)
# ... and, after the states, each lane's plant delay at the step (so that lanes may
# differ in it): a zero delay, CB where the input read now / at v_{k-m-1} / at v_{k-m}
# enters dy/dt, m = 0 (the advance reads this step's input); then its Γ0 and Γ1
D_NOW, D_CNOW, D_C1, D_C0, D_CUR = range(5)
DELAY_ROWS = 5


@njit(cache=True)
def _wrap(i, length):  # type: ignore[no-untyped-def]
    """i mod length for 0 <= i < 2·length, without an integer division."""
    return i - length if i >= length else i


def _simulate_source(nx, nm, nf, lanes, first, count, law, plant, sources, model, fr, options,  # type: ignore[no-untyped-def]
              abandon, switches, out):
    """Simulate the candidates law[first:first + count] and fill ``out``.

    The records are ``batch``'s, by name (their fields are listed there): ``plant``
    (``PlantTables``: Φ row-major, Γ0, Γ1 as tables of delays, one row per delay,
    C, CA, CB, m, fractional), ``sources`` (``Sources``: which delay row each
    candidate reads), ``model`` (``ModelTables``: the predictor's model, its delayed
    copy's C and a split predictor's FIR taps), ``fr`` (``FilterTables``: the
    prediction filter, exact for a held input), ``options`` (``RunOptions``: the
    scenario and the derivative filter), ``abandon`` (``Abandoning``), ``switches``
    (``Switches``: predictor, split predictor, ideal derivative, moments, window;
    run-time values) and ``out`` (``KernelOutput``: acc, div_step, y, u, stop_step).

    Compile-time constants, one specialization per combination: the plant's, the
    model's and the filter's orders (``nm`` 0 without a predictor, ``nf``
    0 for Fr = 1) and the lanes per block; C and the model's rows come as tuples of
    max(order, 1) values.
    """
    literally(nx)
    literally(nm)
    literally(nf)
    literally(lanes)
    # every field by name (a record's field order is not the kernel's business)
    pphi, p_g0, p_g1, pc, pca = plant.phi, plant.gamma0, plant.gamma1, plant.c, plant.ca
    p_cb, p_m, p_frac = plant.cb, plant.m, plant.fractional
    src_row, src_varying = sources.rows, sources.varying
    mphi, mg, mg0, mg1 = model.phi, model.gamma, model.gamma0, model.gamma1
    mc, mca, m_cb, m_m, m_frac = model.c, model.ca, model.cb, model.m, model.fractional
    mdc, taps = model.delayed_c, model.taps
    f_phi, f_g, f_c, f_d = fr.phi, fr.gamma, fr.c, fr.d
    filter_n, dt, n_steps = options.filter_n, options.dt, options.steps
    r_amp, k_ref, d_amp, k_dist = (options.reference, options.k_reference,
                                   options.disturbance, options.k_disturbance)
    u_min, u_max, bound, noise = options.u_min, options.u_max, options.bound, options.noise
    k_window_end = options.k_window_end
    thr, wcols, wvals, check = (abandon.thresholds, abandon.columns, abandon.weights,
                                abandon.check)
    predictor, split, ideal = switches.predictor, switches.split, switches.ideal
    moments, window = switches.moments, switches.window
    acc, div_step, stop_step = out.acc, out.div_step, out.stop_step
    trace_y, trace_u = out.y, out.u
    XP = STATES  # plant states
    XM = XP + nx  # model states
    XMD = XM + nm  # delayed-model states
    NEW = XMD + nm  # next values of all three, written back after the step
    n_taps = taps.shape[0]
    trace = trace_y.shape[1] > 0
    has_noise = noise.shape[0] > 0
    has_thr = thr.shape[0] > 0
    shared_tv = p_m.shape[0] > 1
    # Ring buffers of length m + 2 hold v_{k-m-1} .. v_k; unwritten slots are zero
    # (the loop is at rest before t = 0).
    p_len = np.max(p_m) + 2
    m_len = m_m + 2
    # Allocated once: a table re-allocated per block loses its constant strides.
    S = np.empty((NEW + nx + 2 * nm + DELAY_ROWS + 2 * nx + nf * nf + 4 * nf + 2, lanes))
    DR = NEW + nx + 2 * nm  # each lane's delay: D_NOW.. rows, then Γ0 (nx), Γ1 (nx)
    G0 = DR + DELAY_ROWS
    G1 = G0 + nx
    # the prediction filter: its states and their next values, then its coefficients
    # (the same in every lane: rows, so that the lane loop reads S alone)
    XR = G1 + nx
    NEWR = XR + nf
    FPHI = NEWR + nf
    FG = FPHI + nf * nf
    FC = FG + nf
    FD = FC + nf
    FIR = FD + 1  # a split predictor's FIR output at the step
    lane_row = np.zeros(lanes, dtype=np.int64)  # its delay table row at step 0
    lane_tv = np.zeros(lanes, dtype=np.bool_)  # ... advancing one row per step
    lane_m = np.zeros(lanes, dtype=np.int64)  # its whole samples of delay now
    vbuf = np.empty((p_len, lanes))  # plant input history v = u + d
    wbuf = np.empty((m_len, lanes))  # model input history u1
    m_now = (m_m == 0) and not m_frac
    pred = 1.0 if predictor else 0.0
    ndt = filter_n * dt
    sign = 1.0 if r_amp >= 0.0 else -1.0
    r_abs = abs(r_amp)
    # Where the current u1 enters dyf/dt (see the module docstring, item 3: the
    # delay-free model unless the model delay is zero, and the plant at zero delay):
    # the algebraic solve is one factor, with ("now") or without the plant's current
    # input. A singular law gives NaN, which the loop flags.
    beta = m_cb if (predictor and not m_now) else 0.0
    # model-delay read weights (constant): the delayed model's input seen at t_k
    cm1 = m_cb if m_frac else 0.0
    cm0 = m_cb if (not m_frac and not m_now) else 0.0

    for start in range(first, first + count, lanes):
        nb = min(lanes, first + count - start)  # lanes past nb are padding: inactive
        # the cold parts of a step are helpers typed without the compile-time constants
        # (``x + 0`` drops a literal type), compiled once for every specialization: what
        # each one compiles is the step itself
        block_tv = _start_block(S, vbuf, wbuf, law, start, nb, src_row, src_varying,
                                shared_tv, lane_row, lane_tv, stop_step, ideal, beta,
                                p_cb, f_phi, f_g, f_c, f_d, FPHI + 0, FG + 0, FC + 0, FD + 0)
        pw = 0
        mw = 0
        for k in range(n_steps + 1):
            t = k * dt
            r = r_amp if k >= k_ref else 0.0
            d = d_amp if k >= k_dist else 0.0
            nse = noise[k] if has_noise else 0.0
            w = 0.5 if (k == 0 or k == n_steps) else 1.0  # trapezoid weights
            wu = 0.0 if k == n_steps else 1.0  # the held input ends at t_K
            if k == 0 or block_tv:  # each lane's delay now, as rows of S (inline: per
                # step in a block with a time-varying delay)
                for j in range(lanes):
                    if k > 0 and not lane_tv[j]:
                        continue
                    g = lane_row[j] + (k if lane_tv[j] else 0)
                    m_k = p_m[g]
                    p_frac_k = p_frac[g]
                    p_now = m_k == 0 and not p_frac_k  # zero delay: u enters dy/dt now
                    lane_m[j] = m_k
                    S[DR + D_NOW, j] = 1.0 if p_now else 0.0
                    S[DR + D_CNOW, j] = p_cb if p_now else 0.0
                    S[DR + D_C1, j] = p_cb if p_frac_k else 0.0
                    S[DR + D_C0, j] = p_cb if (not p_frac_k and not p_now) else 0.0
                    # with m = 0 the advance reads this step's input, known only in the
                    # lane loop
                    S[DR + D_CUR, j] = 1.0 if m_k == 0 else 0.0
                    for a in range(nx):
                        S[G0 + a, j] = p_g0[g, a]
                        S[G1 + a, j] = p_g1[g, a]
            m_read0 = _wrap(mw + 2, m_len)
            m_read1 = _wrap(mw + 1, m_len)
            m_cur = m_m == 0
            in_window = r_abs > 0.0 and k_ref <= k < k_window_end
            at_ref = k == k_ref
            for j in range(lanes):
                p_read0 = pw - lane_m[j]  # slot of v_{k-m}
                if p_read0 < 0:
                    p_read0 += p_len
                p_read1 = p_read0 - 1  # slot of v_{k-m-1}
                if p_read1 < 0:
                    p_read1 += p_len
                S[V0, j] = vbuf[p_read0, j]
                S[V1, j] = vbuf[p_read1, j]
                S[W0, j] = wbuf[m_read0, j]
                S[W1, j] = wbuf[m_read1, j]
            if split:  # the FIR over the model input's past: taps outer, lanes inner
                for j in range(lanes):
                    S[FIR, j] = 0.0
                for i in range(n_taps):
                    slot = mw - 1 - i  # u1e_{k−1−i}
                    if slot < 0:
                        slot += m_len
                    tap = taps[i]
                    for j in range(lanes):
                        S[FIR, j] += tap * wbuf[slot, j]
            n_active = 0
            for j in range(lanes):
                # every load first and unconditionally, so the loop if-converts
                kpr = S[KPR, j]
                kpy = S[KPY, j]
                ki = S[KI, j]
                kd = S[KD, j]
                kc1 = S[KC1, j]
                kc2 = S[KC2, j]
                integ = S[INTEG, j]
                was = S[ACTIVE, j] > 0.0
                div = S[DIV, j]
                p_now = S[DR + D_NOW, j] > 0.0
                c_now = S[DR + D_CNOW, j]
                c1 = S[DR + D_C1, j]
                c0 = S[DR + D_C0, j]
                p_cur = S[DR + D_CUR, j] > 0.0
                fir = S[FIR, j]
                # outputs of plant and models
                y = 0.0
                dq = 0.0
                for a in range(nx):
                    y += pc[a] * S[XP + a, j]
                    dq += pca[a] * S[XP + a, j]
                ym = 0.0  # (no predictor: a model of order 0, no states)
                ymd = 0.0
                qm = 0.0
                for a in range(nm):
                    ym += mc[a] * S[XM + a, j]
                    ymd += mdc[a] * S[XMD + a, j]
                    qm += mca[a] * (S[XM + a, j] - S[XMD + a, j])
                # the law and its limits
                ymeas = y + nse
                # the prediction error, through Fr unless Fr = 1; split: Fr acts on y
                # and yf = Fr·y + Gs·u + FIR − Hs·u(t − L) (ym: Gs, ymd: Hs)
                ep = ymeas if split else ymeas - ymd
                ef = S[FD, j] * ep
                for a in range(nf):
                    ef += S[FC + a, j] * S[XR + a, j]
                yf_split = ym + fir + ef - ymd
                yf_plain = (ym + ef) if nf > 0 else (ymeas + ym - ymd)
                yf = yf_split if split else yf_plain
                e = r - yf
                e2 = pred * (ymeas - ymd)
                base = kpr * r - kpy * yf + ki * integ - kc1 * ym
                # both derivative forms, then a select on the form (a run-time value,
                # the same for every lane: the loop stays if-converted)
                q = (dq + c_now * (d - kc2 * e2) + c1 * S[V1, j] + c0 * S[V0, j]
                     + pred * (qm - cm1 * S[W1, j] - cm0 * S[W0, j]))
                inv_now = S[INV_NOW, j]
                inv_lag = S[INV_LAG, j]
                inv = inv_now if p_now else inv_lag
                u1_ideal = (base - kd * q) * inv
                xf_old = S[XF, j]
                z = S[CW, j] * r - yf
                xf = (xf_old + ndt * z) / (1.0 + ndt)
                S[XF, j] = xf_old if ideal else xf
                u1 = u1_ideal if ideal else base + kd * filter_n * (z - xf)
                v_unsat = u1 - kc2 * e2
                uj = min(max(v_unsat, u_min), u_max)
                excess = v_unsat - uj
                u1e = u1 - excess  # the model sees what the plant is really driven by
                # costs; a lane that leaves the bound (or turns NaN) stops counting
                inside = (abs(y) <= bound) & (abs(uj) <= bound)  # False on NaN
                ok = was & inside
                et = r - y
                ae = abs(et)
                S[S_IAE, j] += w * ae if ok else 0.0
                S[S_IAU, j] += wu * abs(uj) if ok else 0.0
                clamp = (excess != 0.0) & (ki * e * excess > 0.0)
                S[INTEG, j] = integ + (0.0 if clamp else dt * e)
                v_new = uj + d
                S[V_NEW, j] = v_new
                S[W_NEW, j] = u1e
                S[DIV, j] = k if (was & ~inside) else div
                S[ACTIVE, j] = 1.0 if ok else 0.0
                n_active += 1 if ok else 0
                S[Y, j] = y
                S[U, j] = uj
                # advance plant, model and delayed model exactly over [t_k, t_k+1)
                v0_held = S[V0, j]
                v0 = v_new if p_cur else v0_held
                v1 = S[V1, j]
                w0_held = S[W0, j]
                w0 = u1e if m_cur else w0_held
                w1 = S[W1, j]
                for a in range(nx):
                    sa = S[G0 + a, j] * v0 + S[G1 + a, j] * v1
                    for b in range(nx):
                        sa += pphi[a * nx + b] * S[XP + b, j]
                    S[NEW + a, j] = sa
                for a in range(nx):
                    S[XP + a, j] = S[NEW + a, j]
                for a in range(nm):
                    sm = mg[a] * u1e
                    sd = mg0[a] * w0 + mg1[a] * w1
                    for b in range(nm):
                        sm += mphi[a * nm + b] * S[XM + b, j]
                        sd += mphi[a * nm + b] * S[XMD + b, j]
                    S[NEW + nx + a, j] = sm
                    S[NEW + nx + nm + a, j] = sd
                for a in range(nm):
                    S[XM + a, j] = S[NEW + nx + a, j]
                    S[XMD + a, j] = S[NEW + nx + nm + a, j]
                for a in range(nf):  # the prediction filter, for the held error
                    sr = S[FG + a, j] * ep
                    for b in range(nf):
                        sr += S[FPHI + a * nf + b, j] * S[XR + b, j]
                    S[NEWR + a, j] = sr
                for a in range(nf):
                    S[XR + a, j] = S[NEWR + a, j]
            # what only some calls need, in lane loops of their own after the step's
            # (a run-time switch outside the hot loop), from the step's y, u and
            # whether the lane counts (ACTIVE): the same operations as inline
            if moments:
                for j in range(lanes):
                    ok = S[ACTIVE, j] > 0.0
                    et = r - S[Y, j]
                    ae = abs(et)
                    uj = S[U, j]
                    S[S_ISE, j] += w * et * et if ok else 0.0
                    S[S_ITAE, j] += w * t * ae if ok else 0.0
                    S[S_ITSE, j] += w * t * et * et if ok else 0.0
                    S[S_ISU, j] += wu * uj * uj if ok else 0.0
            if window and in_window:  # step-response figures, reference to disturbance
                for j in range(lanes):
                    win = S[ACTIVE, j] > 0.0
                    prev = S[YN_PREV, j]
                    peak = S[PEAK_ROW, j]
                    t10 = S[T10_ROW, j]
                    t90 = S[T90_ROW, j]
                    t_out = S[T_OUT_ROW, j]
                    yn = sign * S[Y, j] / r_abs
                    S[PEAK_ROW, j] = yn if (win & (yn > peak)) else peak
                    S[T10_ROW, j] = ((t if at_ref else t - dt * (yn - 0.1) / (yn - prev))
                                     if (win & np.isnan(t10) & (yn >= 0.1)) else t10)
                    S[T90_ROW, j] = ((t if at_ref else t - dt * (yn - 0.9) / (yn - prev))
                                     if (win & np.isnan(t90) & (yn >= 0.9)) else t90)
                    S[T_OUT_ROW, j] = t if (win & (abs(yn - 1.0) > 0.02)) else t_out
                    S[YN_PREV, j] = yn if win else prev
            for j in range(lanes):
                vbuf[pw, j] = S[V_NEW, j]
                wbuf[mw, j] = S[W_NEW, j]
            if trace:
                _record_trace(S, start, nb, k, trace_y, trace_u)
            if has_thr and k % check == check - 1:
                n_active -= _abandon(S, start, nb, k, dt, thr, wcols, wvals, stop_step)
            if k == n_steps or n_active == 0:
                break
            pw = _wrap(pw + 1, p_len)
            mw = _wrap(mw + 1, m_len)

        _finish_block(S, start, nb, dt, moments, window, acc, div_step)


def _named(fn: Any, name: str) -> Any:
    """``fn`` as another function of the same code under ``name``: numba keys its disk
    cache by the function's name, so each dispatcher below has a cache index of its
    own (two processes may then compile one each at the same time)."""
    copy = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__,
                              fn.__closure__)
    copy.__qualname__ = name
    return copy


# The kernel in blocks of ``VECTOR_LANES`` and in one lane: one dispatcher each.
_simulate = njit(cache=True, error_model="numpy")(_named(_simulate_source, "_simulate"))
_simulate_one = njit(cache=True, error_model="numpy")(_named(_simulate_source,
                                                              "_simulate_one"))


# ---------------------------------------------------------------- the cold parts
# What runs once per block, or per step only in traced or abandoning calls, lives in
# these helpers (not the delay rows: per step in a block with a time-varying delay).
# The kernel passes them no compile-time constant (so numba types them once for every
# specialization and a new specialization compiles only the step); each computes
# exactly what the same lines inside the kernel computed. Row offsets come as
# arguments (the kernel's layout is written once), the lane count is S's width, the
# filter order f_g's length.


@njit(cache=True)
def _start_block(S, vbuf, wbuf, law, start, nb, src_row, src_varying, shared_tv,  # type: ignore[no-untyped-def]
                 lane_row, lane_tv, stop_step, ideal, beta, p_cb, f_phi, f_g, f_c, f_d,
                 fphi, fg, fc, fd):
    """Reset the lane table and the delay histories for the block of candidates
    law[start:start + nb] (padding lanes past nb stay inactive) and return whether
    some lane's delay varies in time. ``fphi``, ``fg``, ``fc``, ``fd``: the kernel's rows
    of the filter's coefficients Φ, Γ, C and D."""
    lanes = S.shape[1]
    nf = f_g.shape[0]
    S.fill(0.0)
    vbuf.fill(0.0)
    wbuf.fill(0.0)
    for j in range(nb):
        for c in range(7):
            S[c, j] = law[start + j, c]
        S[ACTIVE, j] = 1.0
        stop_step[start + j] = -1
    shared = src_row.shape[0] == 0
    block_tv = False
    for j in range(lanes):  # padding lanes take the first candidate's delay
        row = start + (j if j < nb else 0)
        lane_row[j] = 0 if shared else src_row[row]
        lane_tv[j] = shared_tv if shared else src_varying[row]
        block_tv |= lane_tv[j]
    for j in range(lanes):
        S[PEAK_ROW, j] = -np.inf
        S[T10_ROW, j] = np.nan
        S[T90_ROW, j] = np.nan
        S[T_OUT_ROW, j] = np.nan
        S[DIV, j] = -1.0
        S[INV_LAG, j] = 1.0
        S[INV_NOW, j] = 1.0
        if ideal:
            d_lag = 1.0 + S[KD, j] * beta
            d_now = 1.0 + S[KD, j] * (beta + p_cb)
            S[INV_LAG, j] = 1.0 / d_lag if abs(d_lag) >= 1e-12 else np.nan
            S[INV_NOW, j] = 1.0 / d_now if abs(d_now) >= 1e-12 else np.nan
        for a in range(nf * nf):
            S[fphi + a, j] = f_phi[a]
        for a in range(nf):
            S[fg + a, j] = f_g[a]
            S[fc + a, j] = f_c[a]
        S[fd, j] = f_d
    return block_tv


@njit(cache=True)
def _record_trace(S, start, nb, k, trace_y, trace_u):  # type: ignore[no-untyped-def]
    """Step k's y and u of the block's active candidates into the traces."""
    for j in range(nb):
        if S[ACTIVE, j] > 0.0:
            trace_y[start + j, k] = S[Y, j]
            trace_u[start + j, k] = S[U, j]


@njit(cache=True)
def _abandon(S, start, nb, k, dt, thr, wcols, wvals, stop_step):  # type: ignore[no-untyped-def]
    """Stop the block's candidates whose running cost exceeds their threshold (at step
    k); return how many stopped.

    The running cost is summed as the cost layer sums F (same terms, same order):
    every increment is non-negative and rounding is monotone, so it never exceeds the
    F a complete run would give."""
    terms_per_row = wcols.shape[0] > 1
    stopped = 0
    for j in range(nb):
        if S[ACTIVE, j] > 0.0:
            running = 0.0
            row = start + j if terms_per_row else 0
            for q in range(wcols.shape[1]):
                wq = wvals[row, q]
                if wq != 0.0:
                    running += wq * (S[S_IAE + wcols[row, q], j] * dt)
            if running > thr[start + j]:
                S[ACTIVE, j] = 0.0
                stop_step[start + j] = k
                stopped += 1
    return stopped


@njit(cache=True)
def _finish_block(S, start, nb, dt, moments, window, acc, div_step):  # type: ignore[no-untyped-def]
    """The block's integrals (scaled by dt) and figures into acc, the groups not
    computed as NaN, and each candidate's divergence step into div_step."""
    for j in range(nb):
        row = start + j
        acc[row, IAE] = S[S_IAE, j] * dt
        acc[row, IAU] = S[S_IAU, j] * dt
        if moments:
            acc[row, ISE] = S[S_ISE, j] * dt
            acc[row, ITAE] = S[S_ITAE, j] * dt
            acc[row, ITSE] = S[S_ITSE, j] * dt
            acc[row, ISU] = S[S_ISU, j] * dt
        else:
            for c in MOMENT_COLUMNS:
                acc[row, c] = np.nan
        if window:
            acc[row, PEAK] = S[PEAK_ROW, j]
            acc[row, T10] = S[T10_ROW, j]
            acc[row, T90] = S[T90_ROW, j]
            acc[row, T_OUT] = S[T_OUT_ROW, j]
        else:
            for c in WINDOW_COLUMNS:
                acc[row, c] = np.nan
        div_step[row] = int(S[DIV, j])

