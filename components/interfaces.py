"""Partial components: the connectors and relations that whole families of
components share, so that a component file is a short declaration."""
from tracdyn.dsl import Component, Eq, Flange, Variable


class PartialTwoFlanges(Component):
    """Two rotational flanges, ``flange_a`` (driving side) and ``flange_b``."""

    flange_a = Flange(description="Flange on the driving side")
    flange_b = Flange(description="Flange on the driven side")


class PartialRigid(PartialTwoFlanges):
    """Two flanges rigidly attached to one body (MSL
    ``Rotational.Interfaces.PartialRigid``): ``phi = flange_a.phi = flange_b.phi``
    [rad] and ``w = flange_a.w = flange_b.w`` [rad/s].

    A subclass adds the torque balance of the body (an inertia, a wheel) or
    of a massless element acting on it (an adhesion slope); it may redeclare
    ``phi`` and ``w`` to describe them in its own terms."""

    phi = Variable(0.0, unit="rad", description="Rotation angle", display_unit="deg")
    w = Variable(0.0, unit="rad/s", description="Angular velocity", display_unit="rpm")

    def equations(self):
        return [
            Eq(self.phi, self.flange_a.phi),
            Eq(self.phi, self.flange_b.phi),
            Eq(self.w, self.flange_a.w),
            Eq(self.w, self.flange_b.w),
        ]


class PartialCompliant(PartialTwoFlanges):
    """A massless compliant element between two flanges (MSL convention):
    ``phi_rel = flange_b.phi - flange_a.phi``, ``tau = flange_b.tau = -flange_a.tau``."""

    phi_rel = Variable(unit="rad", description="Relative rotation angle (flange_b - flange_a)")
    w_rel = Variable(unit="rad/s", description="Relative angular velocity (flange_b - flange_a)")
    tau = Variable(unit="N.m", description="Torque transmitted (torque on flange_b)")

    def equations(self):
        return [
            Eq(self.phi_rel, self.flange_b.phi - self.flange_a.phi),
            Eq(self.w_rel, self.flange_b.w - self.flange_a.w),
            Eq(self.flange_b.tau, self.tau),
            Eq(self.flange_a.tau, -self.tau),
        ]
