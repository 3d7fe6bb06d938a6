"""Selection of one expression by an integer (a mode or law parameter)."""
from __future__ import annotations

import sympy

from .base import EquationFunction


class if_equal(EquationFunction):
    """``a`` where k == j, else ``b``: an exact selection (sympy would
    otherwise expand ``(2 - k) a + (k - 1) b`` and round); one C conditional."""

    nargs = 4
    evaluate_numbers = False

    @classmethod
    def numeric(cls, k, j, a, b):
        return a if k == j else b

    def fdiff(self, argindex=1):
        k, j = self.args[:2]
        return {1: sympy.Integer(0), 2: sympy.Integer(0), 3: if_equal(k, j, 1, 0),
                4: if_equal(k, j, 0, 1)}[argindex]

    def c_code(self, printer):
        k, j, a, b = self.c_args(printer)
        return f"(({k}) == {j} ? ({a}) : ({b}))"


def select(k, options):
    """``options[k - 1]`` for an Integer parameter k = 1 .. n (the C code
    evaluates only the selected option); an expression, not a function node."""
    return sympy.Piecewise(*[(o, sympy.Eq(k, j)) for j, o in enumerate(options[:-1], start=1)],
                           (options[-1], True))
