"""DSL functions with C helpers: tables, the PWM carrier, integer-selected laws."""
import math

import numpy as np
import pytest
import sympy

from tracdyn.dsl import Component, Eq, Output, Parameter, Variable, der, fmu, time
from tracdyn.dsl.functions import table1d, table2d, triangle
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
