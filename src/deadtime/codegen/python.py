"""A tuned controller as a dependency-free Python module (``deadtime export --format python``)."""

from __future__ import annotations

import math
import string

from deadtime.codegen.law import DiscreteLaw


def _number(x: float) -> str:
    """A float literal that reads back to the same bits (infinities as math.inf)."""
    if math.isinf(x):
        return "math.inf" if x > 0 else "-math.inf"
    return repr(float(x))


def _vector(values: tuple[float, ...]) -> str:
    return "(" + ", ".join(_number(v) for v in values) + ("," if len(values) == 1 else "") + ")"


def _rows(flat: tuple[float, ...], n: int) -> str:
    rows = tuple(flat[i * n:(i + 1) * n] for i in range(n))
    return "(" + ", ".join(_vector(r) for r in rows) + ("," if n == 1 else "") + ")"


def _filter_parts(law: DiscreteLaw) -> dict[str, str]:
    """The prediction filter's constants and code (Fr = 1: the Smith predictor's yf)."""
    n = law.filter_order
    if n == 0:
        return {"filter_consts": "", "filter_reset": "", "filter_advance": "",
                "prediction": "        yf = y + ym - ymd\n"}
    parts = {
        "filter_consts": (
            "# prediction filter Fr, exact for the held error ep = y - ymd:\n"
            "# xr+ = FR_PHI xr + FR_GAMMA ep, ef = FR_C xr + FR_D ep, yf = ym + ef\n"
            f"NR = {n}\nFR_PHI = {_rows(law.filter_phi, n)}\n"
            f"FR_GAMMA = {_vector(law.filter_gamma)}\nFR_C = {_vector(law.filter_c)}\n"
            f"FR_D = {_number(law.filter_d)}\n"),
        "filter_reset": "        self.xr = [0.0] * NR\n",
        "prediction": ("        ep = y - ymd\n        ef = FR_D * ep\n"
                       "        for a in range(NR):\n            ef += FR_C[a] * self.xr[a]\n"
                       "        yf = ym + ef\n"),
        "filter_advance": (
            "        new_r = [0.0] * NR\n        for a in range(NR):\n"
            "            sr = FR_GAMMA[a] * ep\n            for b in range(NR):\n"
            "                sr += FR_PHI[a][b] * self.xr[b]\n            new_r[a] = sr\n"
            "        self.xr = new_r\n"),
    }
    if law.split:  # Fr on y; yf = Fr·y + Gs·u + FIR − Hs·u(t − L)
        parts["filter_consts"] = (
            "# the predictor S = Gn - Fr*Pn as one stable system (an unstable model):\n"
            "# yf = ym + fir + ef - ymd, ym = C xm (Gs), ymd = CD xmd (Hs, delayed input),\n"
            "# fir = sum TAPS[i] u1e[k-1-i]; Fr on y, exact for y linear between samples:\n"
            "# xr+ = FR_PHI xr + FR_GAMMA y, ef = FR_C xr + FR_D y\n"
            f"NR = {n}\nFR_PHI = {_rows(law.filter_phi, n)}\n"
            f"FR_GAMMA = {_vector(law.filter_gamma)}\nFR_C = {_vector(law.filter_c)}\n"
            f"FR_D = {_number(law.filter_d)}\nNT = {len(law.taps)}\n"
            f"TAPS = {_vector(law.taps)}\n")
        parts["prediction"] = (
            "        fir = 0.0\n        for i in range(NT):\n"
            "            fir += TAPS[i] * self.line[(self.write + LINE - 1 - i) % LINE]\n"
            "        ep = y\n        ef = FR_D * ep\n"
            "        for a in range(NR):\n            ef += FR_C[a] * self.xr[a]\n"
            "        yf = ym + fir + ef - ymd\n")
    return parts


def render_python(law: DiscreteLaw) -> str:
    """The controller module's text: ``TEMPLATE`` with the law's numbers."""
    n = law.model_order
    k = {name: _number(value) for name, value in law.law.items()} | _filter_parts(law)
    return TEMPLATE.substitute(
        k, header="\n".join(law.header_lines()), title=law.title, dt=_number(law.dt),
        filter_n=_number(law.filter_n), u_min=_number(law.u_min), u_max=_number(law.u_max),
        pred=repr(1.0 if law.predictor else 0.0), n=n, m=law.model_m,
        phi=_rows(law.model_phi, n),
        gamma=_vector(law.model_gamma), gamma0=_vector(law.model_gamma0),
        gamma1=_vector(law.model_gamma1), c=_vector(law.model_c),
        cd=_vector(law.delayed_c) if law.split else "C")


# The generated module; $names are filled in by ``render_python``.
TEMPLATE = string.Template('''"""$header

Usage (one call per sample, every DT seconds):

    controller = Controller()            # at rest; reset(u0, y0) starts at an operating point
    u = controller.step(r, y)            # reference r, measured y -> actuator command u

The law is the simulator's (deadtime, docs/structures.md, "One law for every
structure"), operation for operation: fed the simulated measurement it returns
the simulated u to the last bit. reset(u0, y0) runs it in deviations from a
steady state (u0, y0), so the first step(y0, y0) returns u0: bumpless.
"""

import math

DT = $dt
FILTER_N = $filter_n
U_MIN = $u_min
U_MAX = $u_max
# law coefficients: u1 = KPR*r - KPY*yf + KI*I - KC1*ym + KD*D[CW*r - yf], v = u1 - KC2*e2
KPR = $kpr
KPY = $kpy
KI = $ki
KD = $kd
KC1 = $kc1
KC2 = $kc2
CW = $cw
PRED = $pred
# predictor model, exact for the held input: xm+ = PHI xm + GAMMA u1e,
# xmd+ = PHI xmd + GAMMA0 u1e[k-M] + GAMMA1 u1e[k-M-1], ym = C xm, ymd = CD xmd
N = $n
PHI = $phi
GAMMA = $gamma
GAMMA0 = $gamma0
GAMMA1 = $gamma1
C = $c
CD = $cd
M = $m
LINE = M + 2  # the model input's delay line: u1e[k-M-1] .. u1e[k]
NDT = FILTER_N * DT
$filter_consts

class Controller:
    """$title, sampled every DT seconds."""

    def __init__(self, dt: float = DT) -> None:
        if dt != DT:
            raise ValueError(f"this controller was generated for dt = {DT} s, not {dt}; "
                             "regenerate it with deadtime export --dt")
        self.reset()

    def reset(self, u0: float = 0.0, y0: float = 0.0) -> None:
        """Start at rest at the steady state (u0, y0): while r = y = y0, u = u0."""
        self.u0 = float(u0)
        self.y0 = float(y0)
        self.integ = 0.0
        self.xf = 0.0
        self.xm = [0.0] * N
        self.xmd = [0.0] * N
        self.line = [0.0] * LINE
        self.write = 0
$filter_reset
    def step(self, r: float, y: float) -> float:
        """One sample: the command to hold until the next call."""
        r = r - self.y0
        y = y - self.y0
        xm, xmd = self.xm, self.xmd
        ym = 0.0
        ymd = 0.0
        for a in range(N):
            ym += C[a] * xm[a]
            ymd += CD[a] * xmd[a]
$prediction        e = r - yf
        e2 = PRED * (y - ymd)
        base = KPR * r - KPY * yf + KI * self.integ - KC1 * ym
        z = CW * r - yf
        xf = (self.xf + NDT * z) / (1.0 + NDT)
        self.xf = xf
        u1 = base + KD * FILTER_N * (z - xf)
        v = u1 - KC2 * e2
        u = min(max(v, U_MIN - self.u0), U_MAX - self.u0)
        excess = v - u
        u1e = u1 - excess  # what the plant is driven by, for the model
        clamp = (excess != 0.0) and (KI * e * excess > 0.0)
        self.integ = self.integ + (0.0 if clamp else DT * e)
        if N:
            w0 = u1e if M == 0 else self.line[(self.write + 2) % LINE]
            w1 = self.line[(self.write + 1) % LINE]
            new_m = [0.0] * N
            new_d = [0.0] * N
            for a in range(N):
                sm = GAMMA[a] * u1e
                sd = GAMMA0[a] * w0 + GAMMA1[a] * w1
                for b in range(N):
                    sm += PHI[a][b] * xm[b]
                    sd += PHI[a][b] * xmd[b]
                new_m[a] = sm
                new_d[a] = sd
            self.xm, self.xmd = new_m, new_d
            self.line[self.write] = u1e
            self.write = (self.write + 1) % LINE
$filter_advance        return self.u0 + u
''')
