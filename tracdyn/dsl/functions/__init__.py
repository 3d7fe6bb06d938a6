"""Functions that may appear in equations, each defined once with its
derivative, its numeric value and its C (the protocol: ``base.EquationFunction``).

* ``pwm``: the triangular carrier and its slope, the switch-state selections
  of a PWM leg;
* ``limits``: maximum/minimum (and ``tame``, which puts them in place of
  sympy's Max/Min), clipping, lower bounds, max of three, the 2-norm,
  ``smooth_positive``;
* ``selection``: ``if_equal``, ``select`` by an integer parameter;
* ``tables``: tabulated data (``table1d``, ``table2d``), ``lagrange_weights``;
* ``opaque``: a function given by an expression that stays one node;
* ``numeric``: fast float evaluation of expressions with these functions.
"""
from .base import EquationFunction, Indicator
from .limits import (above, at_least, clip1, inside1, is_max3, max3, maximum, minimum, norm2,
                     norm2_ratio, smooth_positive, tame)
from .numeric import numeric_function, numeric_namespace
from .opaque import opaque
from .pwm import compared, latched, leg_state, positive, triangle, triangle_slope
from .selection import if_equal, select
from .tables import Table1DBase, Table2DBase, lagrange_weights, table1d, table2d

__all__ = [
    "EquationFunction", "Indicator", "Table1DBase", "Table2DBase", "above", "at_least", "clip1", "compared",
    "if_equal", "inside1", "is_max3", "lagrange_weights", "latched", "leg_state", "max3",
    "maximum", "minimum", "norm2", "norm2_ratio", "numeric_function", "numeric_namespace",
    "opaque", "positive", "select", "smooth_positive", "table1d", "table2d", "tame",
    "triangle", "triangle_slope",
]
