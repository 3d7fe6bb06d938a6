"""Functions defined by an expression that stay one node of the model."""
from __future__ import annotations

import sympy

from .base import EquationFunction
from .numeric import numeric_function


class _Opaque(EquationFunction):
    """A function given by an expression of its parameters (see ``opaque``)."""

    evaluate_numbers = False
    definition: tuple = ((), sympy.Integer(0))      # (params, expr)
    _derivatives: dict = {}
    _numeric = None

    def fdiff(self, argindex=1):
        cls = type(self)
        if argindex not in cls._derivatives:
            params, expr = cls.definition
            d = sympy.diff(expr, params[argindex - 1])
            cls._derivatives[argindex] = (sympy.Integer(0) if d == 0 else
                                          opaque(f"{cls.__name__}_d{argindex}", params, d))
        d = cls._derivatives[argindex]
        return d if d == 0 else d(*self.args)

    @classmethod
    def numeric(cls, *args):
        if cls._numeric is None:
            params, expr = cls.definition
            evaluate = numeric_function(list(params), [expr])
            cls._numeric = lambda *values: evaluate(*values)[0]
        return cls._numeric(*args)

    def c_code(self, printer):
        params, expr = self.definition
        return "(" + printer._print(expr.xreplace(dict(zip(params, self.args)))) + ")"


def opaque(name: str, params, expr):
    """A function ``name(*params)`` defined by ``expr`` that stays one node in
    the symbolic model (equations, Jacobians, dependency analysis) and is
    written out only when C is printed; its partial derivatives are opaque
    functions of the same arguments."""
    params = tuple(params)
    return type(name, (_Opaque,), {"nargs": len(params), "definition": (params, expr),
                                   "_derivatives": {}, "_numeric": None})
