"""Functions of equations: the protocol (derivative, numeric value, C), tables,
the PWM carrier, integer-selected laws."""
import math

import numpy as np
import pytest
import sympy

from tracdyn.codegen.c_code import ModelPrinter
from tracdyn.dsl import Component, Eq, Output, Parameter, Variable, der, fmu, time
from tracdyn.dsl.functions import (EquationFunction, clip1, maximum, numeric_function, opaque,
                                   table1d, table2d, triangle, triangle_slope)
from tracdyn.instance import FmuInstance

C11 = table2d("c11_test", [0.1, 0.5, 1.0], [0.0, 0.25], [[2.51, 3.31], [2.88, 3.62], [3.40, 4.12]])
SAT = table1d("saturation_test", [0.0, 1.0, 2.0, 4.0], [0.0, 1.0, 1.5, 1.75])


def test_table_values_and_derivatives_in_python():
    assert float(C11(0.3, 0.125)) == pytest.approx(0.25 * (2.51 + 3.31 + 2.88 + 3.62), rel=1e-12)
    assert float(C11(5.0, 1.0)) == pytest.approx(4.12)                # clamped
    x, y = sympy.symbols("x y")
    assert float(sympy.diff(C11(x, y), x).subs({x: 0.3, y: 0.0})) == pytest.approx(0.37 / 0.4)
    assert float(sympy.diff(SAT(x), x).subs(x, 3.0)) == pytest.approx(0.125)
    assert float(triangle(0.25)) == pytest.approx(0.0) and float(triangle(0.5)) == 1.0


class twice(EquationFunction):
    """A function the printer and the numeric evaluation have never heard of."""

    nargs = 1

    @classmethod
    def numeric(cls, x):
        return 2.0 * x

    def fdiff(self, argindex=1):
        return sympy.Integer(2)

    def c_code(self, printer):
        return f"(2.0*({self.c_args(printer)[0]}))"


def test_a_new_function_needs_nothing_but_its_own_class():
    x = sympy.Symbol("x")
    assert ModelPrinter({x: "X"}, "Tiny").doprint(twice(x) + 1) == "(2.0*(X)) + 1"
    assert numeric_function([x], [twice(x) + 1, sympy.diff(twice(x), x)])(3.0) == [7.0, 2.0]
    assert twice(1.5) == 3.0                                    # sympy eval at numbers


@pytest.mark.parametrize("fn, args", [(triangle, (0.3,)), (triangle, (1.8,)),
                                      (triangle_slope, (0.7,)), (maximum, (1.0, -2.0)),
                                      (SAT, (2.5,)), (C11, (0.7, 0.2))])
def test_the_numeric_value_is_the_value_at_numbers(fn, args):
    x = [sympy.Symbol(f"x{k}") for k in range(len(args))]
    assert float(fn(*args)) == fn.numeric(*args)
    assert numeric_function(x, [fn(*x)])(*args) == [fn.numeric(*args)]


def test_an_opaque_function_is_one_node_with_the_value_of_its_definition():
    a, b = sympy.symbols("a b", real=True)
    f = opaque("clipped_sum", (a, b), clip1(a + b))
    x, y = sympy.symbols("x y")
    assert isinstance(f(0.5, 1.0), f)                           # unevaluated at numbers
    assert f.numeric(0.5, 1.0) == 1.0 and f.numeric(0.25, -0.5) == -0.25
    assert sympy.diff(f(x, y), x).func.__name__ == "clipped_sum_d1"
    assert ModelPrinter({x: "X", y: "Y"}, "Tiny").doprint(f(x, y)) == \
        "(fmin(1.0, fmax(-1.0, X + Y)))"


class Tabulated(Component):
    g = Parameter(0.3)
    nu = Parameter(0.125)
    law = Parameter(1, type=int, min=1, max=2)
    x = Variable(0.5)
    c11 = Output()
    carrier = Output()
    selected = Output()

    def equations(self):
        return [Eq(der(self.x), -SAT(self.x)),
                Eq(self.c11, C11(self.g, self.nu)),
                Eq(self.carrier, triangle(50 * time)),
                Eq(self.selected, sympy.Piecewise((10.0 * self.g, sympy.Eq(self.law, 1)),
                                                  (20.0 * self.g, True)))]


def test_tables_carrier_and_laws_in_an_fmu(build_test_fmu):
    path = build_test_fmu(fmu(Tabulated, rtol=1e-10, atol=1e-12))
    inst = FmuInstance(path)
    try:
        inst.initialize(law=2)
        t, y = inst.run(0.013, 0.001, ["c11", "carrier", "selected", "x"])
        jac = inst.slave.getDirectionalDerivative([inst.vr("der(x)")], [inst.vr("x")], [1.0])
    finally:
        inst.close()
    assert y["c11"][-1] == pytest.approx(float(C11(0.3, 0.125)), rel=1e-12)
    assert np.allclose(y["carrier"], [float(triangle(50 * tk)) for tk in t], atol=1e-12)
    assert y["selected"][-1] == pytest.approx(6.0)
    # x' = -x on [0, 1]: exponential decay through the interpolation
    assert y["x"][-1] == pytest.approx(0.5 * math.exp(-0.013), rel=1e-8)
    assert jac[0] == pytest.approx(-1.0)
