"""Numeric evaluation of model expressions: fast float functions of sympy
expressions (``numeric_function``), every function of an equation evaluated
by its own ``numeric`` method."""
from __future__ import annotations

import functools

import numpy as np
import sympy
from sympy.printing.numpy import NumPyPrinter

from .base import EquationFunction


def numeric_namespace(exprs) -> dict:
    """Python implementations of the functions met in ``exprs``, by the names
    lambdify prints: an ``EquationFunction`` by its ``numeric`` method, any
    other function class outside sympy through sympy's own evaluation at
    numbers."""
    namespace = {}
    for expr in exprs:
        for f in expr.atoms(sympy.Function):
            cls = type(f)
            name = cls.__name__
            if name in namespace:
                continue
            if issubclass(cls, EquationFunction):
                namespace[name] = cls.numeric
            elif not cls.__module__.startswith("sympy"):
                namespace[name] = functools.partial(_sympy_value, cls)
    return namespace


def _sympy_value(cls, *args):
    value = cls(*[sympy.Float(a) for a in args])
    try:
        return float(value)
    except TypeError:
        raise ValueError(f"the function {cls.__name__} has no numeric value at {args}") from None


class _ArgumentPrinter(NumPyPrinter):
    """NumPy printer that prints the model's symbols (``"inertia1.phi"``, not
    Python identifiers) as the names of the plain argument symbols ``_a<k>``,
    so that lambdify need not substitute them (rebuilding large Piecewise
    expressions is slow)."""

    def __init__(self, names):
        super().__init__({"fully_qualified_modules": False, "inline": True,
                          "allow_unknown_functions": True, "user_functions": {}})
        self._names = names

    def _print_Symbol(self, expr):
        name = self._names.get(expr)
        return name if name is not None else super()._print_Symbol(expr)


def numeric_function(args, exprs):
    """A fast numeric function of the symbols ``args`` returning the list of
    the values of ``exprs`` (floats)."""
    exprs = [sympy.sympify(e) for e in exprs]
    if not exprs:
        return lambda *a: []
    plain = [sympy.Symbol(f"_a{k}") for k in range(len(args))]
    printer = _ArgumentPrinter({a: str(p) for a, p in zip(args, plain)})
    fn = sympy.lambdify(plain, exprs, modules=[numeric_namespace(exprs), "numpy"],
                        cse=True, printer=printer)

    def evaluate(*values):
        # IEEE semantics as in the generated C: common subexpressions are
        # hoisted out of Piecewise branches, so a branch not taken may divide
        # by zero; that must give inf/nan, not an exception
        with np.errstate(all="ignore"):
            return [float(v) for v in fn(*[np.float64(v) for v in values])]
    return evaluate
