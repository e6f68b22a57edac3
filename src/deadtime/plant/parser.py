"""A small, safe parser for plant expressions such as ``"2.5*exp(-0.73s)/(10s+1)"``.

Grammar (whitespace ignored; implicit multiplication allowed, as in ``5s`` or
``(s+1)(s+2)``)::

    expr    := term (("+" | "-") term)*
    term    := unary (("*" | "/")? unary)*
    unary   := ("+" | "-") unary | power
    power   := primary (("^" | "**") ("+" | "-")? INTEGER)?
    primary := NUMBER | "s" | "(" expr ")" | "exp" "(" expr ")"

Every value is a rational function of s times a delay e^{-θs}. ``exp`` takes an
argument a + b·s (a constant factor e^a and a delay −b). Terms of a sum must
share their delay, and the final delay must be ≥ 0 (a plant cannot predict).
Nothing is ever evaluated as Python: the input is tokenized and reduced here.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.typing import NDArray

from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant

MAX_LENGTH = 1000
MAX_DEGREE = 40
MAX_EXPONENT = 40


class PlantSyntaxError(DeadtimeError):
    """An expression outside the plant grammar; ``position`` is 0-based."""

    def __init__(self, text: str, position: int, problem: str) -> None:
        self.text = text
        self.position = position
        self.problem = problem
        super().__init__(f"cannot parse plant {text!r} at position {position}: {problem}")


_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_]\w*)|(?P<op>\*\*|[-+*/^()]))"
)


@dataclass(frozen=True)
class _Token:
    kind: str  # "number", "name", "op", "end"
    text: str
    position: int


def _tokenize(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    pos = 0
    while pos < len(text):
        if text[pos].isspace():
            pos += 1
            continue
        match = _TOKEN.match(text, pos)
        if match is None or match.lastgroup is None:
            raise PlantSyntaxError(text, pos, f"unexpected character {text[pos]!r}")
        kind = match.lastgroup
        start = match.start(kind)
        tokens.append(_Token(kind, match.group(kind), start))
        pos = match.end()
    tokens.append(_Token("end", "", len(text)))
    return tokens


Poly = NDArray[np.floating[Any]]


@dataclass(frozen=True)
class _Value:
    """num(s)/den(s)·e^{-delay·s}; polynomials in ascending powers."""

    num: Poly
    den: Poly
    delay: float

    @staticmethod
    def constant(c: float) -> _Value:
        return _Value(np.array([c]), np.array([1.0]), 0.0)

    @property
    def is_polynomial(self) -> bool:
        return self.den.size == 1 and self.delay == 0.0


def _trim(poly: Poly) -> Poly:
    return P.polytrim(poly, 0.0) if poly.size > 1 else poly


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0

    # -------------------------------------------------------------- helpers
    @property
    def tok(self) -> _Token:
        return self.tokens[self.i]

    def error(self, problem: str, token: _Token | None = None) -> PlantSyntaxError:
        where = (token or self.tok).position
        return PlantSyntaxError(self.text, where, problem)

    def accept(self, *ops: str) -> _Token | None:
        if self.tok.kind == "op" and self.tok.text in ops:
            tok = self.tok
            self.i += 1
            return tok
        return None

    def expect(self, op: str) -> None:
        if self.accept(op) is None:
            found = self.tok.text or "end of input"
            raise self.error(f"expected {op!r}, found {found!r}")

    def check_degree(self, value: _Value, token: _Token) -> _Value:
        if max(value.num.size, value.den.size) - 1 > MAX_DEGREE:
            raise self.error(f"polynomial degree exceeds {MAX_DEGREE}", token)
        if not (np.all(np.isfinite(value.num)) and np.all(np.isfinite(value.den))):
            raise self.error("coefficients overflow to infinity", token)
        return value

    # -------------------------------------------------------------- grammar
    def parse(self) -> _Value:
        if self.tok.kind == "end":
            raise self.error("empty expression")
        value = self.expr()
        if self.tok.kind != "end":
            raise self.error(f"unexpected {self.tok.text!r}")
        return value

    def expr(self) -> _Value:
        value = self.term()
        while (op := self.accept("+", "-")) is not None:
            rhs = self.term()
            if not math.isclose(value.delay, rhs.delay, rel_tol=1e-12, abs_tol=1e-12):
                raise self.error(
                    "terms with different delays cannot be added: the plant must be "
                    "G(s)·exp(-θs) with a single delay",
                    op,
                )
            sign = 1.0 if op.text == "+" else -1.0
            num = P.polyadd(P.polymul(value.num, rhs.den), sign * P.polymul(rhs.num, value.den))
            value = self.check_degree(
                _Value(_trim(num), P.polymul(value.den, rhs.den), value.delay), op
            )
        return value

    def term(self) -> _Value:
        value = self.unary()
        while True:
            start = self.tok
            if (op := self.accept("*", "/")) is not None:
                rhs = self.unary()
                divide = op.text == "/"
            elif start.kind in ("number", "name") or (start.kind == "op" and start.text == "("):
                rhs = self.unary()  # implicit multiplication: "5s", "(s+1)(s+2)"
                divide = False
            else:
                return value
            if divide:
                if np.all(rhs.num == 0.0):
                    raise self.error("division by zero", start)
                value = _Value(P.polymul(value.num, rhs.den), P.polymul(value.den, rhs.num),
                               value.delay - rhs.delay)
            else:
                value = _Value(P.polymul(value.num, rhs.num), P.polymul(value.den, rhs.den),
                               value.delay + rhs.delay)
            self.check_degree(value, start)

    def unary(self) -> _Value:
        if (op := self.accept("-", "+")) is not None:
            value = self.unary()
            return value if op.text == "+" else _Value(-value.num, value.den, value.delay)
        return self.power()

    def power(self) -> _Value:
        base = self.primary()
        op = self.accept("^", "**")
        if op is None:
            return base
        negative = self.accept("-") is not None
        if not negative:
            self.accept("+")
        tok = self.tok
        if tok.kind != "number" or not tok.text.isdigit():
            raise self.error("an exponent must be an integer literal such as 2 or 3")
        self.i += 1
        k = int(tok.text)
        if k > MAX_EXPONENT:
            raise self.error(f"exponent {k} exceeds {MAX_EXPONENT}", tok)
        num, den = P.polypow(base.num, k), P.polypow(base.den, k)
        if negative:
            if np.all(base.num == 0.0):
                raise self.error("zero raised to a negative power", tok)
            num, den = den, num
        delay = base.delay * (-k if negative else k)
        return self.check_degree(_Value(num, den, delay), tok)

    def primary(self) -> _Value:
        tok = self.tok
        if tok.kind == "number":
            self.i += 1
            number = float(tok.text)
            if not math.isfinite(number):
                raise self.error("number out of range", tok)
            return _Value.constant(number)
        if tok.kind == "name":
            self.i += 1
            if tok.text == "s":
                return _Value(np.array([0.0, 1.0]), np.array([1.0]), 0.0)
            if tok.text == "exp":
                self.expect("(")
                arg = self.expr()
                self.expect(")")
                return self.exponential(arg, tok)
            raise self.error(f"unknown name {tok.text!r}: only 's' and 'exp' are allowed", tok)
        if self.accept("(") is not None:
            value = self.expr()
            self.expect(")")
            return value
        found = tok.text or "end of input"
        raise self.error(f"expected a number, 's', 'exp(...)' or '(', found {found!r}")

    def exponential(self, arg: _Value, tok: _Token) -> _Value:
        num = _trim(arg.num)
        if not arg.is_polynomial or num.size > 2:
            raise self.error("exp() takes a + b*s (a delay), nothing else", tok)
        constant = float(num[0])
        slope = float(num[1]) if num.size == 2 else 0.0
        if constant > 700.0:
            raise self.error("exp() of a constant overflows", tok)
        return _Value(np.array([math.exp(constant)]), np.array([1.0]), -slope)


def parse_plant(text: str) -> Plant:
    """Parse a plant expression into a :class:`Plant`.

    Examples: ``"exp(-5s)/(s+1)^3"``, ``"exp(-4*s)/(s^2+2*s+1)"``,
    ``"2.5*exp(-0.73s)/(10s+1)"``.

    Raises:
        PlantSyntaxError: the text is outside the grammar (message gives the position).
        ValueError: the expression is well formed but not a plant (improper,
            negative delay, zero denominator).
    """
    if not isinstance(text, str):
        raise TypeError(f"plant expression must be a str, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise PlantSyntaxError(text[:40] + "...", MAX_LENGTH,
                               f"longer than {MAX_LENGTH} characters")
    value = _Parser(text).parse()
    if value.delay < 0.0:
        if value.delay > -1e-12:
            value = _Value(value.num, value.den, 0.0)
        else:
            raise DeadtimeError(
                f"plant {text!r} has a negative delay ({value.delay:g} s): exp(+θs) would "
                "predict the future"
            )
    num = _trim(value.num)[::-1]
    den = _trim(value.den)[::-1]
    if np.all(num == 0.0):
        raise DeadtimeError(f"plant {text!r} is identically zero")
    return Plant(tuple(num), tuple(den), value.delay)
