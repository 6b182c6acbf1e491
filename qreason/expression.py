"""The safe expression language of domain descriptions: arithmetic over ``obs[i]``, never ``eval``.

An expression is parsed with :mod:`ast` and compiled into a tree of plain Python closures; only
numbers, ``+ - * / // % **`` (and unary ``-``, ``+``), ``obs[i]`` (a whole number ``i >= 0``),
the constants ``pi``, ``tau``, ``e`` and the functions of :data:`FUNCTIONS` are accepted.
Anything else (names, attributes, strings, comprehensions, lambdas, keyword arguments) is refused
with an :class:`~qreason.errors.InputError` naming the field the expression came from.

>>> Expression("degrees(atan2(obs[1], obs[0]))", "theta")([0.0, 1.0])
90.0
>>> number("radians(180)", "band") == math.pi
True
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from qreason.errors import InputError

__all__ = ["FUNCTIONS", "Expression", "number", "observe_all"]

#: The functions an expression may call.
FUNCTIONS: dict[str, Callable[..., float]] = {
    "atan2": math.atan2, "sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin,
    "acos": math.acos, "atan": math.atan, "sqrt": math.sqrt, "exp": math.exp, "log": math.log,
    "degrees": math.degrees, "radians": math.radians, "hypot": math.hypot, "abs": abs, "min": min, "max": max,
}
_CONSTANTS = {"pi": math.pi, "tau": math.tau, "e": math.e}
_BINARY = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
           ast.Div: lambda a, b: a / b, ast.FloorDiv: lambda a, b: a // b, ast.Mod: lambda a, b: a % b,
           ast.Pow: lambda a, b: a**b}
_UNARY = {ast.USub: lambda a: -a, ast.UAdd: lambda a: a}


class Expression:
    """A safe arithmetic expression over ``obs[i]`` (see the module docstring).

    :param text: the expression, e.g. ``atan2(obs[1], obs[0])``.
    :param where: the field it comes from (named in error messages).
    :raises InputError: a syntax error, an unknown name, an unsafe construct.
    """

    def __init__(self, text: str, where: str) -> None:
        self.text, self.where = text, where
        if not isinstance(text, str) or not text.strip() or len(text) > 500:
            raise InputError(f"{where}: an expression must be a non-empty string of at most 500 characters")
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise InputError(f"{where}: {text!r} is not a valid expression ({exc.msg})") from exc
        self.indices: set[int] = set()
        self._fn = self._compile(tree.body)

    def _fail(self, what: str) -> InputError:
        allowed = "numbers, + - * / // % **, obs[i], pi, tau, e and " + ", ".join(sorted(FUNCTIONS))
        return InputError(f"{self.where}: {what} in {self.text!r}; allowed: {allowed}")

    def _compile(self, node: ast.AST) -> Callable[[Sequence[float]], float]:
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float) and not isinstance(node.value, bool):
            value = float(node.value)
            return lambda obs: value
        if isinstance(node, ast.Name):
            if node.id in _CONSTANTS:
                value = _CONSTANTS[node.id]
                return lambda obs: value
            if node.id == "obs":
                raise self._fail("'obs' must be indexed (obs[0])")
            raise self._fail(f"unknown name {node.id!r}")
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            op, left, right = _BINARY[type(node.op)], self._compile(node.left), self._compile(node.right)
            return lambda obs: op(left(obs), right(obs))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            uop, operand = _UNARY[type(node.op)], self._compile(node.operand)
            return lambda obs: uop(operand(obs))
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and node.value.id == "obs":
            index = node.slice
            if not (isinstance(index, ast.Constant) and type(index.value) is int and index.value >= 0):
                raise self._fail("obs must be indexed by a whole number >= 0")
            i = index.value
            self.indices.add(i)
            return lambda obs: float(obs[i])
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                raise self._fail("only the listed functions may be called")
            if node.func.id not in FUNCTIONS:
                raise self._fail(f"unknown function {node.func.id!r}")
            if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
                raise self._fail("keyword and starred arguments are not allowed")
            fn, args = FUNCTIONS[node.func.id], [self._compile(a) for a in node.args]
            return lambda obs: fn(*(a(obs) for a in args))
        raise self._fail(f"{type(node).__name__} is not allowed")

    @property
    def constant(self) -> bool:
        """Whether the expression reads no observation."""
        return not self.indices

    def __call__(self, obs: Sequence[float]) -> float:
        """The value for one observation.

        :param obs: the plant's observation.
        :raises InputError: a math error (``sqrt(-1)``, division by zero, overflow).
        """
        try:
            return float(self._fn(obs))
        except IndexError as exc:
            raise InputError(f"{self.where}: {self.text!r} reads obs[{max(self.indices)}], but the plant's observation "
                             f"has {len(obs)} values ({list(obs)}); index from 0 to {len(obs) - 1}") from exc
        except (ArithmeticError, ValueError, TypeError) as exc:
            raise InputError(f"{self.where}: {self.text!r} failed on observation {list(obs)}: {exc}") from exc


def number(value: Any, where: str) -> float:
    """A finite number, written as one or as a constant expression (``"-pi"``, ``"radians(2)"``).

    :param value: the TOML value.
    :param where: the field it comes from.
    """
    if isinstance(value, bool):
        raise InputError(f"{where}: expected a number, got {value!r}")
    if isinstance(value, int | float):
        x = float(value)
    elif isinstance(value, str):
        expr = Expression(value, where)
        if not expr.constant:
            raise InputError(f"{where}: {value!r} must not read obs[...]")
        x = expr([])
    else:
        raise InputError(f"{where}: expected a number, got {value!r}")
    if not math.isfinite(x):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return x


def observe_all(observe: Sequence[Expression], obs: np.ndarray) -> np.ndarray:
    """The variables' values for one plant observation.

    :param observe: one expression per variable.
    :param obs: the observation.
    """
    flat = np.asarray(obs, dtype=float).ravel().tolist()
    return np.array([e(flat) for e in observe], dtype=float)
