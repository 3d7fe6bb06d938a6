"""Adhesion slope: the wheel-rail torque linearised about an operating point,
a rotational damper to ground whose coefficient may be negative."""
from tracdyn.dsl import Eq, Parameter, Variable, fmu

from components.interfaces import PartialTwoFlanges


class AdhesionSlope(PartialTwoFlanges):
    """Linear wheel-rail torque on a wheel: ``tau = tau0 + eta (w - w0)``.

    Seed 000's system (5) puts the adhesion characteristic into the wheel
    equations as ``eta_i phi_i'`` on the right-hand side: about an operating
    point (wheel speed ``w0``, rail torque ``tau0`` on the wheel) the torque
    that the rail exerts on the wheel changes with the wheel speed by the
    slope ``eta`` of the adhesion characteristic referred to the wheel::

        tau = tau0 + eta (w - w0)            [N.m], eta in N.m.s/rad

    Signs: ``tau`` is the torque *on the wheel* (a traction load is
    negative); ``eta > 0`` on the falling branch of the creep curve (more
    slip, less adhesion, so less braking torque on a faster wheel), i.e. a
    *negative* viscous damping ``d = -eta``; ``eta < 0`` is an ordinary
    viscous damper to ground with ``d = -eta`` (e.g. a rotor's bearing or
    field damping). In terms of ``WheelRailContact``'s outputs, at a vehicle
    speed held constant, ``eta = -d_wheel = -dF_ds r**2 / v_ref``.

    The element is massless and rigid: both flanges have the wheel's angle
    and speed, ``flange_a.tau + flange_b.tau + tau = 0``. Two exports:

    * ``AdhesionSlope``: ``flange_a`` angle_to_torque, ``flange_b`` free --
      for a free flange of the wheel (the end of a chain);
    * ``AdhesionSlopeInline``: ``flange_a`` angle_to_torque (to the body
      it acts on), ``flange_b`` torque_to_angle (passes the body's angle
      and speed on to the next compliant element and adds that element's
      torque to its own) -- for a body in the middle of a chain, whose two
      flanges are both taken (a wheel between the hollow shaft and the axle).

    Power into the wheel: ``tau w``; with ``tau0 = w0 = 0``, ``eta w**2`` (a
    source of energy for eta > 0, the self-excitation of seed 000).
    """

    eta = Parameter(1.0e4, unit="N.m.s/rad",
                    description="Slope of the rail torque on the wheel against the wheel speed "
                                "(> 0: falling branch, negative damping)")
    w0 = Parameter(0.0, unit="rad/s", description="Wheel speed of the operating point")
    tau0 = Parameter(0.0, unit="N.m", description="Rail torque on the wheel at the operating point")
    phi = Variable(unit="rad", description="Wheel angle", display_unit="deg")
    w = Variable(unit="rad/s", description="Wheel speed", display_unit="rpm")
    tau = Variable(unit="N.m", description="Rail torque on the wheel, tau0 + eta (w - w0)")

    def equations(self):
        return [
            Eq(self.phi, self.flange_a.phi),
            Eq(self.phi, self.flange_b.phi),
            Eq(self.w, self.flange_a.w),
            Eq(self.w, self.flange_b.w),
            Eq(self.tau, self.tau0 + self.eta * (self.w - self.w0)),
            Eq(self.flange_a.tau + self.flange_b.tau + self.tau, 0),
        ]


EXPORTS = [
    fmu(AdhesionSlope, flange_a="angle_to_torque", flange_b=None,
        stop_time=0.1, step_size=1e-4),
    fmu(AdhesionSlope, "AdhesionSlopeInline", flange_a="angle_to_torque",
        flange_b="torque_to_angle", stop_time=0.1, step_size=1e-4,
        description="Adhesion slope on a body in the middle of a chain "
                    "(passes the body's motion on)"),
]
