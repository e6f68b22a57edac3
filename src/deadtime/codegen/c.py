"""A tuned controller as C99 (``deadtime export --format c``): a header and a source.

A state struct with fixed-size buffers (the model's delay line sized here, at
generation: no malloc), ``init`` and ``step``; nothing beyond ``math.h``. Compile
without fast-math: fused multiply-adds (``-ffp-contract=fast`` on a target with
FMA) change the last bits; ``-ffp-contract=off`` gives the simulator's numbers.
"""

from __future__ import annotations

import math
import re
import string

from deadtime.codegen.law import DiscreteLaw
from deadtime.errors import DeadtimeError


def _number(x: float) -> str:
    """A double literal that reads back to the same bits."""
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    text = repr(float(x))
    return text if any(c in text for c in ".eE") else text + ".0"


def _array(values: tuple[float, ...]) -> str:
    return "{" + ", ".join(_number(v) for v in values) + "}"


def check_name(name: str) -> str:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,40}", name):
        raise DeadtimeError(f"--name must be a C identifier (letters, digits, _), got {name!r}")
    return name


def render_c(law: DiscreteLaw, name: str = "deadtime_ctrl") -> tuple[str, str]:
    """(header, source) for the controller ``name``: ``name_state``, ``name_init``,
    ``name_step`` (``HEADER`` and ``SOURCE`` with the law's numbers)."""
    name = check_name(name)
    n = law.model_order
    parts = (_model_parts(law) if n else dict.fromkeys(
        ("state_model", "model_consts", "init_model", "outputs", "advance", "model_input"),
        "")) | _filter_parts(law)
    values = {name_: _number(v) for name_, v in law.law.items()} | parts | {
        "comment": "\n".join(f" * {line}" for line in law.header_lines()), "name": name,
        "NAME": name.upper(), "guard": name.upper() + "_H", "dt": _number(law.dt),
        "filter_n": _number(law.filter_n), "u_min": _number(law.u_min),
        "u_max": _number(law.u_max), "pred": repr(1.0 if law.predictor else 0.0), "n": str(n)}
    return HEADER.substitute(values), SOURCE.substitute(values)


def _filter_parts(law: DiscreteLaw) -> dict[str, str]:
    """The prediction filter's state, constants and code (Fr = 1: the Smith predictor's
    yf, and nothing else)."""
    n = law.filter_order
    if n == 0:
        return {"filter_state": "", "filter_consts": "", "filter_init": "",
                "filter_advance": "", "prediction": "    double yf = y + ym - ymd;\n"}
    rows = ", ".join(_array(law.filter_phi[i * n:(i + 1) * n]) for i in range(n))
    consts = (f"#define NR {n}\n"
              f"static const double FR_PHI[{n}][{n}] = {{{rows}}};\n"
              f"static const double FR_GAMMA[{n}] = {_array(law.filter_gamma)};\n"
              f"static const double FR_C[{n}] = {_array(law.filter_c)};\n"
              f"static const double FR_D = {_number(law.filter_d)};\n")
    prediction = FILTERED_PREDICTION
    if law.split:  # Fr on y; yf = Fr·y + Gs·u + FIR − Hs·u(t − L)
        consts += f"#define NT {len(law.taps)}\n" + (
            f"static const double TAPS[{len(law.taps)}] = {_array(law.taps)};\n"
            if law.taps else "")
        prediction = ("    double fir = 0.0;\n" + (FIR_SUM if law.taps else "")
                      + SPLIT_PREDICTION)
    return {
        "filter_state": f"    double xr[{n}];   /* the prediction filter Fr */\n",
        "filter_consts": consts,
        "filter_init": "    for (int a = 0; a < NR; a++) s->xr[a] = 0.0;\n",
        "prediction": prediction, "filter_advance": FILTER_ADVANCE}


def _model_parts(law: DiscreteLaw) -> dict[str, str]:
    """The predictor model's declarations and code (a law without a model has none)."""
    n = law.model_order
    rows = ", ".join(_array(law.model_phi[i * n:(i + 1) * n]) for i in range(n))
    return {
        "state_model": (f"    double xm[{n}];   /* the model's delay-free states */\n"
                        f"    double xmd[{n}];  /* its delayed copy */\n"
                        f"    double line[{law.delay_line}];  /* model input u1e[k-M-1] .. "
                        "u1e[k] */\n    int write;        /* the slot u1e[k] goes to */\n"),
        "model_consts": (f"#define M {law.model_m}\n#define LINE {law.delay_line}\n"
                         f"static const double PHI[{n}][{n}] = {{{rows}}};\n"
                         f"static const double GAMMA[{n}] = {_array(law.model_gamma)};\n"
                         f"static const double GAMMA0[{n}] = {_array(law.model_gamma0)};\n"
                         f"static const double GAMMA1[{n}] = {_array(law.model_gamma1)};\n"
                         f"static const double C[{n}] = {_array(law.model_c)};\n"
                         f"static const double CD[{n}] = "
                         f"{_array(law.delayed_c if law.split else law.model_c)};\n"),
        "init_model": INIT_MODEL, "outputs": OUTPUTS, "advance": ADVANCE,
        "model_input": MODEL_INPUT,
    }


FILTERED_PREDICTION = """    double ep = y - ymd;  /* the prediction error, through Fr */
    double ef = FR_D * ep;
    for (int a = 0; a < NR; a++) ef += FR_C[a] * s->xr[a];
    double yf = ym + ef;
"""
# a split predictor (an unstable model): Fr on y, the FIR over the model input's past
FIR_SUM = ("    for (int i = 0; i < NT; i++)\n"
           "        fir += TAPS[i] * s->line[(s->write + LINE - 1 - i) % LINE];\n")
SPLIT_PREDICTION = """    double ep = y;  /* Fr acts on y; ym: Gs, ymd: Hs on the delayed input */
    double ef = FR_D * ep;
    for (int a = 0; a < NR; a++) ef += FR_C[a] * s->xr[a];
    double yf = ym + fir + ef - ymd;
"""
FILTER_ADVANCE = """    {
        double new_r[NR];
        for (int a = 0; a < NR; a++) {
            double sr = FR_GAMMA[a] * ep;
            for (int b = 0; b < NR; b++) sr += FR_PHI[a][b] * s->xr[b];
            new_r[a] = sr;
        }
        for (int a = 0; a < NR; a++) s->xr[a] = new_r[a];
    }
"""
MODEL_INPUT = "    double u1e = u1 - excess;  /* what drives the plant, for the model */\n"
INIT_MODEL = """    for (int a = 0; a < N; a++) { s->xm[a] = 0.0; s->xmd[a] = 0.0; }
    for (int j = 0; j < LINE; j++) s->line[j] = 0.0;
    s->write = 0;
"""
OUTPUTS = """    for (int a = 0; a < N; a++) {
        ym += C[a] * s->xm[a];
        ymd += CD[a] * s->xmd[a];
    }
"""
ADVANCE = """    {
        double w0 = (M == 0) ? u1e : s->line[(s->write + 2) % LINE];
        double w1 = s->line[(s->write + 1) % LINE];
        double new_m[N], new_d[N];
        for (int a = 0; a < N; a++) {
            double sm = GAMMA[a] * u1e;
            double sd = GAMMA0[a] * w0 + GAMMA1[a] * w1;
            for (int b = 0; b < N; b++) {
                sm += PHI[a][b] * s->xm[b];
                sd += PHI[a][b] * s->xmd[b];
            }
            new_m[a] = sm;
            new_d[a] = sd;
        }
        for (int a = 0; a < N; a++) { s->xm[a] = new_m[a]; s->xmd[a] = new_d[a]; }
        s->line[s->write] = u1e;
        s->write = (s->write + 1) % LINE;
    }
"""
# The header and the source; $names are filled in by ``render_c``.
HEADER = string.Template("""/*
${comment}
 *
 * ${name}_init(&s, u0, y0) starts at rest at the steady state (u0, y0); then call
 * u = ${name}_step(&s, r, y) once per sample, every ${NAME}_DT seconds.
 */
#ifndef ${guard}
#define ${guard}

#define ${NAME}_DT ${dt}

typedef struct {
    double u0, y0;    /* the operating point the law runs around */
    double integ;     /* the integrator */
    double xf;        /* the derivative filter */
${state_model}${filter_state}} ${name}_state;

void ${name}_init(${name}_state *s, double u0, double y0);
double ${name}_step(${name}_state *s, double r, double y);

#endif
""")
SOURCE = string.Template("""/*
${comment}
 *
 * The law is the simulator's (deadtime, docs/structures.md, "One law for every
 * structure"), operation for operation. Compile without fast-math and with
 * -ffp-contract=off to get its numbers to the last bit.
 */
#include <math.h>
#include "${name}.h"

#define DT ${NAME}_DT
#define N ${n}
static const double FILTER_N = ${filter_n};
static const double U_MIN = ${u_min};
static const double U_MAX = ${u_max};
static const double KPR = ${kpr};
static const double KPY = ${kpy};
static const double KI = ${ki};
static const double KD = ${kd};
static const double KC1 = ${kc1};
static const double KC2 = ${kc2};
static const double CW = ${cw};
static const double PRED = ${pred};
${model_consts}${filter_consts}
void ${name}_init(${name}_state *s, double u0, double y0)
{
    s->u0 = u0;
    s->y0 = y0;
    s->integ = 0.0;
    s->xf = 0.0;
${init_model}${filter_init}}

double ${name}_step(${name}_state *s, double r, double y)
{
    const double ndt = FILTER_N * DT;
    double ym = 0.0, ymd = 0.0;
    r = r - s->y0;
    y = y - s->y0;
${outputs}${prediction}    double e = r - yf;
    double e2 = PRED * (y - ymd);
    double base = KPR * r - KPY * yf + KI * s->integ - KC1 * ym;
    double z = CW * r - yf;
    double xf = (s->xf + ndt * z) / (1.0 + ndt);
    s->xf = xf;
    double u1 = base + KD * FILTER_N * (z - xf);
    double v = u1 - KC2 * e2;
    double lo = U_MIN - s->u0, hi = U_MAX - s->u0;
    double u = (lo > v) ? lo : v;
    u = (hi < u) ? hi : u;
    double excess = v - u;
${model_input}    int clamp = (excess != 0.0) && (KI * e * excess > 0.0);
    s->integ = s->integ + (clamp ? 0.0 : DT * e);
${advance}${filter_advance}    return s->u0 + u;
}
""")
