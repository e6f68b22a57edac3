"""Output-error identification of a process model with an exact delay.

Model (``docs/identification.md``): before the record the process sat in a steady
state with the input at u0 (the first sample's unless given), so

    y_k = y0 + K·(g ∗ (u − u0))_k             (self-regulating)
    y_k = y0 + b·(t_k − t_0) + K·(g ∗ (u − u0))_k   (integrating: the start may ramp)

g the unit-gain dynamics with e^{−θs}, simulated exactly for the held input
(``deadtime.simulate.forced``). With ``initial="estimate"`` the record may start
in a transient: the free motions of the model's state (the modes of its
denominator) are added, with coefficients x0_i fitted like K.

K, y0 (and b, x0_i) enter linearly and are solved for by least squares at every
trial of the dynamic parameters and θ (variable projection), which MINPACK's
Levenberg–Marquardt (``scipy.optimize.least_squares(method="lm")``) searches, the
residual clipping its argument to the search box. Every step of the fit computes
with no BLAS (``deadtime.small_matrices``, ``math.fsum``): a fit gives the same bits
on every machine (docs/campaigns.md, "Reproducible where").
The search over θ is global: a profile over a grid of θ (each point fitted
from several starts), then the best points refined with θ free. The record's
last ``holdout`` share is not fitted: it scores the model on data it has not
seen, and ``auto`` picks a model by an information criterion there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import OptimizeResult, least_squares

from deadtime import portable
from deadtime.blas import one_blas_thread
from deadtime.errors import DeadtimeError
from deadtime.identify.data import Record, check_record
from deadtime.identify.models import MODELS, ProcessModel, get_model
from deadtime.plant.model import Plant
from deadtime.simulate.forced import forced_response_tf, free_responses
from deadtime.small_matrices import lstsq, matmul, matvec, symmetric_pinv

FloatArray = NDArray[np.float64]

THETA_GRID = 20  # profile points over [0, θ_max]
FRESH_STARTS = 2  # fresh starts per profile point (cycling through them), besides the warm one
WHITENESS_LAGS = 25
# Residuals below this share of the output's range count as an exact fit (noise-free
# data): such fits tie, and the criterion's penalty picks the simpler model.
EXACT_FIT = 1e-9
# How the record starts: from a steady state, or in a transient whose state is estimated.
INITIAL_CONDITIONS = ("steady", "estimate")
# A fit (%) below this, on the fitted part or the held-out tail, is reported as a doubt.
GOOD_FIT = 90.0


@dataclass(frozen=True)
class Whiteness:
    """Are the residuals white? Ljung–Box over the first ``lags`` autocorrelations."""

    lags: int
    statistic: float
    p_value: float
    inside_band: float  # share of the autocorrelations within ±1.96/√N

    @property
    def white(self) -> bool:
        return self.p_value > 0.05


@dataclass(frozen=True)
class Identification:
    """A fitted process model and how well it fits.

    Attributes:
        model: the model family.
        parameters: K, the dynamic parameters, θ (s), and the offsets y0 (and the
            initial slope b of an integrating model).
        stderr: the standard error of each parameter (from the Jacobian at the fit).
        ci95: 95 % intervals (value ± t·stderr; θ's clipped at 0).
        fit_percent: 100·(1 − ‖y − ŷ‖/‖y − ȳ‖) on the fitting part.
        holdout_fit_percent: the same on the held-out tail (None without one).
        nrmse: ‖y − ŷ‖/(√N·range of y) on the fitting part.
        whiteness: the residuals' whiteness test on the fitting part.
        criterion: AIC on the held-out tail (on the fitting part without one).
        record, u0, y_model: the data, the input's initial steady value, the model
            output over the whole record.
        n_fit: samples fitted.
        alternatives: with ``auto``, every model's (name, criterion, fit %), and
            ``reason`` says why this one.
        covariance: the parameters' covariance (σ²·(JᵀJ)⁺, rows and columns in the
            order of ``parameters``), from which ``stderr`` comes.
    """

    model: ProcessModel
    parameters: dict[str, float]
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    fit_percent: float
    holdout_fit_percent: float | None
    nrmse: float
    whiteness: Whiteness
    criterion: float
    record: Record
    u0: float
    y_model: FloatArray
    n_fit: int
    alternatives: tuple[tuple[str, float, float], ...] = field(default=())
    reason: str = ""
    covariance: FloatArray | None = field(default=None, compare=False, repr=False)

    @property
    def plant(self) -> Plant:
        return self.model.plant(self.parameters)

    @property
    def expression(self) -> str:
        """The plant as a ``--plant`` expression."""
        return self.model.expression(self.parameters)

    @property
    def theta_interval(self) -> tuple[float, float]:
        """θ's 95 % interval, in seconds: the natural delay range for robust tuning."""
        return self.ci95["theta"]

    @property
    def residuals(self) -> FloatArray:
        return np.asarray(self.record.y - self.y_model)

    def summary(self) -> str:
        lines = [f"model: {self.model.name}  {self.model.form}"]
        for name, value in self.parameters.items():
            lo, hi = self.ci95[name]
            lines.append(f"  {name:<6} = {value:.6g}   ± {self.stderr[name]:.3g}   "
                         f"95 % [{lo:.6g}, {hi:.6g}]")
        for name, value in self.model.derived(self.parameters).items():
            lines.append(f"  {name:<6} = {value:.6g}")
        held = ("" if self.holdout_fit_percent is None
                else f", held-out tail {self.holdout_fit_percent:.2f} %")
        lines.append(f"fit: {self.fit_percent:.2f} % on the fitted part{held}; "
                     f"NRMSE {self.nrmse:.3g}")
        w = self.whiteness
        if self.exact:
            lines.append("residuals: at rounding level (an exact fit)")
        else:
            lines.append(f"residuals: Ljung–Box p = {w.p_value:.3g} over {w.lags} lags "
                         f"({'white' if w.white else 'not white: structure left in them'}), "
                         f"{w.inside_band:.0%} of autocorrelations inside ±1.96/√N")
        if self.reason:
            lines.append(self.reason)
        lines.append(f"plant: {self.expression}")
        return "\n".join(lines)

    def doubts(self) -> list[str]:
        """Why this model should not be trusted as it is ([] when the diagnostics pass):
        a fit below ``GOOD_FIT`` % on either part, or residuals that are not white."""
        out = []
        worst = min(self.fit_percent, self.holdout_fit_percent if self.holdout_fit_percent
                    is not None else self.fit_percent)
        if worst < GOOD_FIT:
            out.append(f"the fit is {worst:.2f} %, below {GOOD_FIT:g} %")
        if not self.whiteness.white and not self.exact:
            out.append("the residuals are not white")
        return out

    @property
    def exact(self) -> bool:
        """Residuals at rounding level (noise-free data fitted exactly): their whiteness
        says nothing then."""
        return self.nrmse < EXACT_FIT

    def doubt_note(self) -> str:
        """The doubts with their likely causes, in one sentence ("" without doubts)."""
        doubts = self.doubts()
        if not doubts:
            return ""
        return (f"check the model first: {' and '.join(doubts)}. Likely causes: the process "
                f"was not at rest at u = {self.u0:.6g} before the first sample (give --u0 "
                "with the input's steady value, or --initial estimate if the record starts "
                "in a transient), or another model fits it better (--model sopdt, "
                "sopdt-zero, integrating or auto)")

    def to_dict(self) -> dict[str, object]:
        return {
            "model": self.model.name, "form": self.model.form,
            "parameters": self.parameters, "stderr": self.stderr,
            "ci95": {k: list(v) for k, v in self.ci95.items()},
            "derived": self.model.derived(self.parameters),
            "plant": self.expression, "theta_interval": list(self.theta_interval),
            "fit_percent": self.fit_percent, "holdout_fit_percent": self.holdout_fit_percent,
            "nrmse": self.nrmse, "criterion": self.criterion,
            "whiteness": {"lags": self.whiteness.lags, "ljung_box": self.whiteness.statistic,
                          "p_value": self.whiteness.p_value,
                          "inside_band": self.whiteness.inside_band,
                          "white": self.whiteness.white},
            "samples": self.record.size, "fitted_samples": self.n_fit,
            "dt": self.record.dt, "u0": self.u0,
            "alternatives": [{"model": m, "criterion": c, "holdout_fit_percent": f}
                             for m, c, f in self.alternatives],
            "reason": self.reason, "doubts": self.doubts(),
        }


# ---------------------------------------------------------------------- the fit
class _Problem:
    """One model on one record: the linear solve inside every residual."""

    def __init__(self, model: ProcessModel, record: Record, u0: float, y0: float | None,
                 n_fit: int, theta_max: float, initial: str = "steady") -> None:
        self.model, self.record, self.n_fit, self.u0 = model, record, n_fit, u0
        self.initial = initial
        self.v = record.u - u0
        self.elapsed = record.t - record.t[0]
        self.dt = record.dt
        self.y0_given = y0
        self.target = record.y - (y0 if y0 is not None else 0.0)
        duration = self.elapsed[n_fit - 1]
        self.theta_max = theta_max
        # search space: log T, log ζ (positive), Tz scaled by the record, θ as is
        self.lower, self.upper = [], []
        for name in model.dynamic:
            if name == "T":
                self.lower.append(math.log(self.dt / 20.0))
                self.upper.append(math.log(20.0 * duration))
            elif name == "zeta":
                self.lower.append(math.log(0.05))
                self.upper.append(math.log(20.0))
            else:  # Tz
                self.lower.append(-5.0)
                self.upper.append(5.0)
        self.scale = duration

    def dynamic(self, z: FloatArray) -> tuple[float, ...]:
        out = []
        for name, value in zip(self.model.dynamic, z, strict=True):
            out.append(float(value * self.scale) if name == "Tz" else math.exp(value))
        return tuple(out)

    def encode(self, values: dict[str, float]) -> list[float]:
        return [values[n] / self.scale if n == "Tz" else math.log(values[n])
                for n in self.model.dynamic]

    def response(self, dynamic: tuple[float, ...], theta: float) -> FloatArray:
        """The unit-gain model's response to the input's deviation from u0."""
        num, den = self.model.unit_tf(dynamic)
        return forced_response_tf(np.asarray(num), np.asarray(den), theta, self.v, self.dt)

    def free(self, dynamic: tuple[float, ...]) -> FloatArray:
        """The free motions the record's initial state may add (``initial="estimate"``):
        the modes of the model's denominator, but for an integrator's constant one when
        y0 is estimated (the offset is that mode already)."""
        if self.initial != "estimate":
            return np.zeros((self.record.size, 0))
        den = np.asarray(self.model.unit_tf(dynamic)[1], dtype=float)
        if self.model.integrating and self.y0_given is None:
            den = den[:-1]  # T s² + s → T s + 1: the constant mode is y0
        return free_responses(den, self.dt, self.record.size)

    def regressors(self, z: FloatArray, theta: float) -> FloatArray:
        dynamic = self.dynamic(z)
        response = self.response(dynamic, theta)
        columns = [response]
        if self.y0_given is None:
            columns.append(np.ones_like(response))
        if self.model.integrating:
            columns.append(self.elapsed)
        return np.column_stack([*columns, self.free(dynamic)])

    def solve(self, z: FloatArray, theta: float) -> tuple[FloatArray, FloatArray]:
        """(linear coefficients, model output over the whole record)."""
        x = self.regressors(z, theta)
        beta = _lstsq(x[:self.n_fit], self.target[:self.n_fit])
        return beta, matvec(x, beta) + (self.y0_given or 0.0)

    def residual(self, z: FloatArray, theta: float) -> FloatArray:
        x = self.regressors(z, theta)
        fit, target = x[:self.n_fit], self.target[:self.n_fit]
        return np.asarray(target - matvec(fit, _lstsq(fit, target)))

    def fit_fixed_theta(self, theta: float, starts: list[list[float]],
                        max_nfev: int = 30) -> tuple[float, FloatArray]:
        best: tuple[float, FloatArray] = (math.inf, np.asarray(starts[0]))
        lower, upper = np.asarray(self.lower), np.asarray(self.upper)
        for start in starts:
            z0 = np.clip(start, lower, upper)
            r = _minpack(lambda z: self.residual(np.clip(z, lower, upper), theta), z0,
                         max_nfev=max_nfev * (z0.size + 1), x_scale=1.0)
            if r.cost < best[0]:
                best = (float(r.cost), np.clip(r.x, lower, upper))
        return best

    def fit_free(self, z: FloatArray, theta: float) -> tuple[float, FloatArray, float]:
        lower = [*self.lower, 0.0]
        upper = [*self.upper, self.theta_max]
        x0 = np.clip([*z, theta], lower, upper)
        scale = np.r_[np.ones(len(z)), max(self.dt, self.theta_max / 10.0)]
        lo, hi = np.asarray(lower), np.asarray(upper)

        def residual(p: FloatArray) -> FloatArray:
            q = np.clip(p, lo, hi)
            return self.residual(q[:-1], float(q[-1]))

        r = _minpack(residual, x0, x_scale=scale, xtol=1e-14, ftol=1e-14, gtol=1e-14,
                     max_nfev=400 * (x0.size + 1))
        x = np.clip(r.x, lo, hi)
        return float(r.cost), x[:-1], float(x[-1])

    def starts(self) -> list[list[float]]:
        duration = self.scale
        t_values = portable.geomspace(max(2.0 * self.dt, duration / 300.0), duration / 3.0, 3)
        out = []
        for t in t_values:
            values = {"T": float(t), "zeta": 1.0, "Tz": 0.0}
            out.append(self.encode(values))
            if "zeta" in self.model.dynamic:
                out.append(self.encode(values | {"zeta": 0.4}))
            if "Tz" in self.model.dynamic:
                out.append(self.encode(values | {"Tz": float(t)}))
                out.append(self.encode(values | {"Tz": -0.5 * float(t)}))
        return out


def _theta_interval(problem: _Problem, z: FloatArray, theta: float, rss: float, dof: int,
                    stderr: float) -> tuple[float, float]:
    """θ's 95 % profile-likelihood interval: the delays whose best fit (every other
    parameter refitted) has RSS ≤ RSS*·(1 + F(0.95; 1, N − p)/(N − p)).

    The output is only piecewise smooth in θ for a model of relative degree one
    (each sample's response has a kink where θ crosses a multiple of dt), where
    the Jacobian's interval is too narrow; the profile needs no derivative.
    """
    from scipy import stats  # 0.7 s to import: only where a fit needs it

    limit = rss * (1.0 + float(stats.f.ppf(0.95, 1, dof)) / dof)
    start = [list(z)]

    def excess(value: float) -> float:
        return 2.0 * problem.fit_fixed_theta(value, start, max_nfev=100)[0] - limit

    ends = []
    step = max(stderr, problem.dt / 10.0) if math.isfinite(stderr) else problem.dt
    for direction in (-1.0, 1.0):
        inner, outer = theta, theta + direction * step
        for _ in range(40):  # walk out until the profile passes the limit
            if outer < 0.0:
                outer = 0.0
            if outer > problem.theta_max:
                outer = problem.theta_max
            if excess(outer) > 0.0 or outer in (0.0, problem.theta_max):
                break
            inner, outer = outer, outer + direction * step
            step *= 1.5
        if excess(outer) <= 0.0:  # the limit is not reached inside [0, θ_max]
            ends.append(outer)
            continue
        for _ in range(30):  # bisect to a hundredth of a sample
            if abs(outer - inner) <= problem.dt / 100.0:
                break
            mid = 0.5 * (inner + outer)
            if excess(mid) > 0.0:
                outer = mid
            else:
                inner = mid
        ends.append(0.5 * (inner + outer))
    return (max(ends[0], 0.0), ends[1])


def _dot(a: FloatArray, b: FloatArray) -> float:
    """Σ a_i b_i correctly rounded (math.fsum): the same bits on every machine, as
    BLAS's dot is not."""
    return math.fsum(np.multiply(a, b).tolist())


def _norm(v: FloatArray) -> float:
    return math.sqrt(_dot(v, v))


def _mean(v: FloatArray) -> float:
    return math.fsum(v.tolist()) / v.size


def _lstsq(x: FloatArray, y: FloatArray) -> FloatArray:
    """numpy's lstsq (rcond=None: ε·max(n, p)) in a fixed order of operations."""
    rcond = float(np.finfo(float).eps) * max(x.shape)
    return np.asarray(lstsq(np.ascontiguousarray(x), np.ascontiguousarray(y), rcond))


def _minpack(fun: Callable[[FloatArray], FloatArray], x0: FloatArray,
             **options: Any) -> OptimizeResult:
    """Levenberg–Marquardt (MINPACK, which computes with no BLAS: the same bits on every
    machine); bounds are the residual's own (it clips its argument)."""
    return least_squares(fun, x0, method="lm", **options)


def _fit_percent(y: FloatArray, model: FloatArray) -> float:
    spread = _norm(y - _mean(y))
    error = _norm(y - model)
    return 100.0 * (1.0 - error / spread) if spread > 0.0 else (100.0 if error == 0 else -math.inf)


def _whiteness(residuals: FloatArray) -> Whiteness:
    e = residuals - _mean(residuals)
    n = e.size
    lags = max(1, min(WHITENESS_LAGS, n // 4))
    denom = _dot(e, e)
    if denom == 0.0:
        return Whiteness(lags, 0.0, 1.0, 1.0)
    r = np.array([_dot(e[:-k], e[k:]) / denom for k in range(1, lags + 1)])
    q = n * (n + 2) * math.fsum((r * r / (n - np.arange(1, lags + 1))).tolist())
    from scipy import stats

    return Whiteness(lags, q, float(stats.chi2.sf(q, lags)),
                     float(np.mean(np.abs(r) <= 1.96 / math.sqrt(n))))


def _criterion(residuals: FloatArray, parameters: int, span: float) -> float:
    """AIC = N·ln(RSS/N) + 2p, the RSS floored at an exact fit's (see EXACT_FIT)."""
    n = residuals.size
    rss = max(_dot(residuals, residuals), n * (EXACT_FIT * span) ** 2)
    return n * math.log(rss / n) + 2.0 * parameters


def _fit_model(model: ProcessModel, record: Record, u0: float, y0: float | None,
               n_fit: int, theta_max: float, initial: str = "steady") -> Identification:
    problem = _Problem(model, record, u0, y0, n_fit, theta_max, initial)
    grid = np.linspace(0.0, theta_max, THETA_GRID + 1)
    profile = []
    starts = problem.starts()
    previous: FloatArray | None = None
    for j, theta in enumerate(grid):
        fresh = [starts[(j * FRESH_STARTS + i) % len(starts)] for i in range(FRESH_STARTS)]
        trial = starts if previous is None else [list(previous), *fresh]
        cost, z = problem.fit_fixed_theta(float(theta), trial)
        profile.append((cost, float(theta), z))
        previous = z
    best: tuple[float, FloatArray, float] | None = None
    for _cost, theta, z in sorted(profile, key=lambda item: item[0])[:3]:
        refined = problem.fit_free(z, theta)
        if best is None or refined[0] < best[0]:
            best = refined
    assert best is not None
    _, z, theta = best
    beta, y_model = problem.solve(z, theta)
    return _statistics(problem, z, theta, beta, y_model)


def _linear_names(problem: _Problem) -> list[str]:
    names = ["K"]
    if problem.y0_given is None:
        names.append("y0")
    if problem.model.integrating:
        names.append("slope")
    if problem.initial == "estimate":
        width = problem.free(problem.dynamic(np.zeros(len(problem.model.dynamic)))).shape[1]
        names += [f"x0_{i + 1}" for i in range(width)]
    return names


def _statistics(problem: _Problem, z: FloatArray, theta: float, beta: FloatArray,
                y_model: FloatArray) -> Identification:
    model, record, n_fit = problem.model, problem.record, problem.n_fit
    dynamic = problem.dynamic(z)
    linear = dict(zip(_linear_names(problem), beta.tolist(), strict=True))
    values = {"K": linear["K"], **dict(zip(model.dynamic, dynamic, strict=True)),
              "theta": theta}
    extra = {k: v for k, v in linear.items() if k != "K"}
    names = [*values, *extra]
    point = np.array([*values.values(), *extra.values()])

    def output(p: FloatArray) -> FloatArray:
        params = dict(zip(names, p.tolist(), strict=True))
        y = params["K"] * problem.response(tuple(params[n] for n in model.dynamic),
                                           max(params["theta"], 0.0))
        y = y + params.get("y0", problem.y0_given or 0.0)
        if model.integrating:
            y = y + params["slope"] * problem.elapsed
        free = problem.free(tuple(params[n] for n in model.dynamic))
        for i in range(free.shape[1]):
            y = y + params[f"x0_{i + 1}"] * free[:, i]
        return np.asarray(y[:n_fit])

    # Jacobian of the full model (every parameter) by central differences
    base = output(point)
    jac = np.empty((n_fit, point.size))
    for i, value in enumerate(point):
        h = 1e-6 * max(abs(value), problem.dt if names[i] == "theta" else 1e-3)
        up, down = point.copy(), point.copy()
        up[i] += h
        down[i] = value - h
        if names[i] == "theta" and down[i] < 0.0:
            down[i] = value
            jac[:, i] = (output(up) - base) / h
            continue
        jac[:, i] = (output(up) - output(down)) / (up[i] - down[i])
    residuals = record.y[:n_fit] - y_model[:n_fit]
    dof = max(n_fit - point.size, 1)
    sigma2 = _dot(residuals, residuals) / dof
    cov = sigma2 * symmetric_pinv(matmul(np.ascontiguousarray(jac.T), jac), 1e-15)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    from scipy import stats

    t_crit = float(stats.t.ppf(0.975, dof))
    stderr = dict(zip(names, se.tolist(), strict=True))
    ci95 = {n: (v - t_crit * s, v + t_crit * s) for n, v, s in zip(names, point, se, strict=True)}
    ci95["theta"] = _theta_interval(problem, z, theta, _dot(residuals, residuals), dof,
                                    stderr["theta"])
    holdout = record.size - n_fit
    tail = slice(n_fit, None)
    span = float(np.ptp(record.y)) or 1.0
    criterion_part = (record.y[tail] - y_model[tail]) if holdout else residuals
    return Identification(
        model=model, parameters={n: float(v) for n, v in zip(names, point, strict=True)},
        stderr=stderr, ci95=ci95,
        fit_percent=_fit_percent(record.y[:n_fit], y_model[:n_fit]),
        holdout_fit_percent=(_fit_percent(record.y[tail], y_model[tail]) if holdout else None),
        nrmse=_norm(residuals) / (math.sqrt(n_fit) * span),
        whiteness=_whiteness(residuals),
        criterion=_criterion(criterion_part, point.size, span),
        record=record, u0=problem.u0, y_model=y_model, n_fit=n_fit, covariance=cov,
    )


def identify(t: ArrayLike, u: ArrayLike, y: ArrayLike, model: str = "auto", *,
             holdout: float = 0.25, u0: float | None = None, y0: float | None = None,
             theta_max: float | None = None, initial: str = "steady") -> Identification:
    """Fit a process model with an exact delay to a record of input u and output y
    (``identify_record`` with the arrays checked first; see there)."""
    return identify_record(check_record(t, u, y), model, holdout=holdout, u0=u0, y0=y0,
                           theta_max=theta_max, initial=initial)


def delay_range_hint(interval: tuple[float, float], theta: float) -> tuple[float, float]:
    """The delay range to tune over: θ's 95 % interval and at least θ ± 10 % (the
    interval is the fit's statistical uncertainty, often far narrower than the
    delay's variation in operation, above all when the model family is wrong)."""
    lo, hi = min(interval[0], 0.9 * theta), max(interval[1], 1.1 * theta)
    if hi <= 0.0:  # no delay: a token range above 0 (a delay range must stay above 0)
        return 1e-3, 1e-2
    return (lo if lo > 0.0 else hi / 100.0), hi


def check_holdout(holdout: float) -> None:
    if not (isinstance(holdout, float | int) and 0.0 <= holdout <= 0.5):
        raise DeadtimeError(f"holdout must be a share in [0, 0.5], got {holdout!r}")


def identify_record(record: Record, model: str = "auto", *, holdout: float = 0.25,
                    u0: float | None = None, y0: float | None = None,
                    theta_max: float | None = None,
                    initial: str = "steady") -> Identification:
    """Fit a process model with an exact delay to a record of input u and output y.

    Args:
        t, u, y: uniformly sampled time, process input (held between samples) and
            output, starting from a steady state unless ``initial="estimate"``.
        model: ``fopdt``, ``sopdt``, ``sopdt-zero``, ``integrating`` or ``auto``
            (all four, the lowest information criterion on the held-out tail).
        holdout: the record's last share not fitted, to score the model on (0: none).
        u0: the input's steady value before the record (default: its first sample).
        y0: the output's (default: estimated).
        theta_max: the largest delay searched (default: half the fitted part).
        initial: ``"steady"`` (the process sat at (u0, y0) before the record) or
            ``"estimate"``: the record may start in a transient; the model's initial
            state is estimated too (its free motions as extra linear parameters
            ``x0_1`` …; the input before the record is still taken as u0).

    Raises:
        DeadtimeError: bad data, or too few samples after the delay to fit.
    """
    check_holdout(holdout)
    if initial not in INITIAL_CONDITIONS:
        raise DeadtimeError(f"initial must be one of {', '.join(INITIAL_CONDITIONS)}, got "
                            f"{initial!r}")
    n_fit = record.size - round(holdout * record.size)
    if u0 is None:
        u0 = float(record.u[0])
    moves = np.flatnonzero(record.u[:n_fit] != u0)
    if moves.size == 0:
        raise DeadtimeError("the input does not move in the fitted part of the record "
                            f"(the first {n_fit} samples): nothing to identify")
    duration = float(record.t[n_fit - 1] - record.t[0])
    theta_max = 0.5 * duration if theta_max is None else float(theta_max)
    if not (math.isfinite(theta_max) and theta_max > 0.0):
        raise DeadtimeError(f"theta_max must be a finite delay > 0, got {theta_max!r}")
    names = list(MODELS) if model == "auto" else [get_model(model).name]
    with one_blas_thread():  # the same bits on every machine and executor (deadtime.blas)
        fits = [_fit_model(MODELS[name], record, u0, y0, n_fit, theta_max, initial)
                for name in names]
    for fit in fits:
        _check_enough_after_delay(fit, int(moves[0]))
    if len(fits) == 1:
        return fits[0]
    return _pick(fits)


def _check_enough_after_delay(fit: Identification, first_move: int) -> None:
    record = fit.record
    theta = fit.parameters["theta"]
    after = int(np.sum(record.t[:fit.n_fit] >= record.t[first_move] + theta))
    needed = max(10, 3 * len(fit.parameters))
    if after < needed:
        raise DeadtimeError(
            f"too few samples after the delay: the {fit.model.name} fit puts θ at {theta:.4g} s, "
            f"which leaves {after} fitted sample(s) after the first input change responds "
            f"(at least {needed} are needed): record longer, or hold out less")


def _pick(fits: list[Identification]) -> Identification:
    ranked = sorted(fits, key=lambda f: (f.criterion, len(f.parameters)))
    best = ranked[0]
    alternatives = tuple((f.model.name, f.criterion, f.holdout_fit_percent
                          if f.holdout_fit_percent is not None else f.fit_percent) for f in fits)
    where = "the held-out tail" if best.holdout_fit_percent is not None else "the fitted part"
    others = "; ".join(f"{f.model.name} {f.criterion:.1f} ({len(f.parameters)} parameters)"
                       for f in ranked[1:])
    reason = (f"auto: {best.model.name} has the lowest AIC on {where} ({best.criterion:.1f}, "
              f"{len(best.parameters)} parameters; {others}); fits that agree to within "
              f"{EXACT_FIT:g} of the output's range tie and the simpler one is taken")
    return Identification(**{**best.__dict__, "alternatives": alternatives, "reason": reason})
