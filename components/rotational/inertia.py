"""Rotational inertia with two rigidly attached flanges."""
from tracdyn.dsl import Eq, Parameter, Variable, der, fmu

from components.interfaces import PartialRigid


class Inertia(PartialRigid):
    """1-D rotational inertia: ``J * der(w) = flange_a.tau + flange_b.tau``.

    J in kg.m2, torques in N.m; angle and speed from ``PartialRigid``."""

    J = Parameter(1.0, unit="kg.m2", positive=True, description="Moment of inertia")
    a = Variable(unit="rad/s2", description="Angular acceleration")

    def equations(self):
        return super().equations() + [
            Eq(der(self.phi), self.w),
            Eq(self.a, der(self.w)),
            Eq(self.J * self.a, self.flange_a.tau + self.flange_b.tau),
        ]


EXPORTS = [fmu(Inertia, flange_a="torque_to_angle", flange_b="torque_to_angle")]
