"""Named drives of the project: torsion chains with documented parameters.

``fully_suspended_drive()`` -- the 7-mass fully-suspended drive of seeds 001 and 002
===================================================================================

Seeds 001/002 (CTU Prague, Dybala) model a Taurus-like fully-suspended
(hollow-shaft) drive as a free chain of 7 inertias (002 Fig. 3)::

    rotor -k_R- pinion =mesh(i)= gear -k_gh- hs_a -k_hs- hs_b -k_c- wheel_a -k_ax- wheel_b

(hs_a, hs_b: the hollow-shaft joints, our reading: on the gear side and on the wheel side),
but print no inertias or stiffnesses, only the natural frequencies (Table 1:
0, 6, 57, 337, 572, 857, 2403 Hz), the mode descriptions (Table 2) and the
modes 5 and 7 with the rotor-shaft stiffness k_R scaled from 80 % to 210 %
(002 Table 4). The values below are identified from all of these at once by
``tracdyn.analysis.identify`` (study ``experiments/fully_suspended_drive.py``,
results/fully_suspended_drive/report.md). Angles are physical: the rotor and
the pinion turn ``ratio`` times faster than the gear; ``k_R`` and
``k_mesh`` are referred to the pinion (mesh deflection = ratio phi_gear -
phi_pinion), the other values to the wheel side.

=================  =========  ==========  ==========================================================
parameter          value      unit        how it was fixed or identified (source)
=================  =========  ==========  ==========================================================
ratio              3.9        --          fixed: S002's 572 Hz = 800 - 3 f1 resonance at rotor 154
                                          rad/s with f1 = 76 Hz implies p = 3 and i = 3.9
                                          (PARAMETERS.md 2, 8a). Undetermined by any frequency:
                                          i trades exactly against i^2 (J_rotor, J_pinion,
                                          k_R, k_mesh)
J_wheel (each)     125        kg m^2      fixed: sets the overall scale, which no frequency can
                                          (PARAMETERS.md 8a: 120-140; 1.4 uses 125 with k_axle 8e6)
J_rotor            15.1       kg m^2      fixed: the data leave the rotor's share of the drive
                                          free (PARAMETERS.md 2: 15-25); 15.1 = the rotor inertia of
                                          components/electrical/induction_machine.py
J_pinion           0.70       kg m^2      fixed: the data leave the scale of the motor-and-gear side
                                          against the wheel set free. 0.70 puts J_gear + J_hs_a +
                                          J_hs_b = 59 inside PARAMETERS.md 8a's 40-60; 8a's pinion
                                          range 0.8-1.2 and its 40-60 cannot both hold (0.8 -> 70)
J_gear             41.696     kg m^2      identified
J_hs_a             11.353     kg m^2      identified (weakly against J_hs_b, see the report)
J_hs_b             5.9377     kg m^2      identified
k_R                3.6866e7   N m/rad     identified (rotor shaft, pinion side; Table 4 varies it)
k_mesh             1.0212e8   N m/rad     identified (pinion side)
k_gear_hs          1.0695e8   N m/rad     identified (gear - hollow-shaft joint)
k_hs               9.4287e7   N m/rad     identified (hollow-shaft body between the joints)
k_coupling         1.9556e5   N m/rad     identified (hollow shaft - wheel set); Table 1's 6 Hz
                                          forces it; PARAMETERS.md 8a's 1e6-3e6 would give 13-22 Hz
k_axle             7.9673e6   N m/rad     identified (PARAMETERS.md 6.1: 5.5e6-1.2e7)
=================  =========  ==========  ==========================================================

The drive reproduces Table 1 and all 28 values of Table 4 within 1 Hz or
0.5 % (worst: 0.3 of that band) and has the Table 2 mode characters
(energy shares in the report). It supersedes PARAMETERS.md 6.2, whose
frequencies are close but whose mode 5 has only 24 % of its strain energy in
the rotor shaft (Table 4 needs about 55 %: at 150 % k_R it gives 608 Hz
instead of 642 Hz). The published tables themselves (``TABLE1_HZ``,
``TABLE4``, ``TABLE2`` and their identification targets) live with the
studies that compare with them, in ``experiments/published.py``. The free
chain has no damping (the seeds' basic model); add it per coupling
(``Coupling.d``) or as an extra matrix (``TorsionChain.damped_modes``).
"""
from __future__ import annotations

from .analysis.identify import ChainModel, Param
from .analysis.torsion import Coupling, TorsionChain

NAMES = ["rotor", "pinion", "gear", "hs_a", "hs_b", "wheel_a", "wheel_b"]
COUPLING_NAMES = ["rotor_shaft", "mesh", "gear_hs", "hollow_shaft", "coupling", "axle"]
K_R_INDEX = 0            # the rotor shaft k_R in ``chain.couplings``
MESH_INDEX = 1           # the gear mesh (ratio != 1)
WHEEL_INDICES = (5, 6)   # the wheels in ``chain.inertias``
PINION_INDEX = 1

# the stored (identified) drive; see the module docstring for how each was fixed
FULLY_SUSPENDED = {
    "J_rotor": 15.1, "J_pinion": 0.70, "J_gear": 41.696, "J_hs_a": 11.353, "J_hs_b": 5.9377,
    "J_wheel": 125.0, "ratio": 3.9,
    "k_R": 3.6866e7, "k_mesh": 1.0212e8, "k_gear_hs": 1.0695e8, "k_hs": 9.4287e7,
    "k_coupling": 1.9556e5, "k_axle": 7.9673e6,
}

# the values fixed from outside knowledge (not identifiable from frequencies), with the reason
FIXED = {
    "ratio": "S002: 572 Hz = 800 Hz - 3 f1 at rotor 154 rad/s with f1 = 76 Hz implies p = 3 and "
             "i = 3.9 (PARAMETERS.md 2, 8a); no frequency can tell the gear ratio, which trades "
             "exactly against i^2 (J_rotor, J_pinion, k_R, k_mesh)",
    "J_wheel": "sets the overall scale (all inertias and stiffnesses times one factor leave every "
               "frequency unchanged): PARAMETERS.md 8a 120-140 kg m2; 1.4 uses 125 with k_axle 8e6",
    "J_rotor": "the data leave the rotor's share of the drive side free: PARAMETERS.md 2 gives "
               "15-25 kg m2; 15.1 = the rotor inertia of "
               "components/electrical/induction_machine.py",
    "J_pinion": "the data leave the scale of the drive side (rotor ... hollow shaft) against the "
                "wheel set free (the 2e5 N m/rad coupling decouples them above 6 Hz): 0.70 kg m2 "
                "puts J_gear + J_hs_a + J_hs_b = 59 inside PARAMETERS.md 8a's 40-60 kg m2 (8a's "
                "pinion range 0.8-1.2 cannot hold at the same time)",
}


def fully_suspended_parameters(**overrides) -> dict:
    """The stored parameter values (a copy), optionally with some replaced."""
    values = dict(FULLY_SUSPENDED)
    unknown = set(overrides) - set(values)
    if unknown:
        raise KeyError(f"unknown parameters {sorted(unknown)}; known: {sorted(values)}")
    values.update(overrides)
    return values


def equivalent_parameters(ratio: float | None = None, scale: float = 1.0, **overrides) -> dict:
    """Stored values moved along the exact invariances, so every natural
    frequency stays as it is: another gear ratio (the pinion-side J_rotor,
    J_pinion, k_R, k_mesh times (ratio_stored / ratio)^2) and/or every inertia
    and stiffness times ``scale``. E.g. ``equivalent_parameters(ratio=3.4)``
    for PARAMETERS.md's p = 2 motor (J_rotor then becomes 19.9 kg m^2)."""
    v = fully_suspended_parameters(**overrides)
    if ratio is not None:
        q = (v["ratio"] / ratio) ** 2
        v.update({k: v[k] * q for k in ("J_rotor", "J_pinion", "k_R", "k_mesh")}, ratio=ratio)
    return {k: (x if k == "ratio" else x * scale) for k, x in v.items()}


def fully_suspended_drive(k_R_factor: float = 1.0, **overrides) -> TorsionChain:
    """The project's fully-suspended drive (module docstring), undamped.

    ``k_R_factor`` scales the rotor-shaft stiffness (seed 002 Table 4's
    k_RX / k_R0); keyword overrides replace stored values by name (e.g.
    ``J_wheel=130``). To change the gear ratio or the scale and keep every
    frequency: ``fully_suspended_drive(**equivalent_parameters(ratio=3.4))``."""
    v = fully_suspended_parameters(**overrides)
    return TorsionChain(
        [v["J_rotor"], v["J_pinion"], v["J_gear"], v["J_hs_a"], v["J_hs_b"],
         v["J_wheel"], v["J_wheel"]],
        [Coupling(v["k_R"] * k_R_factor, name="rotor_shaft"),
         Coupling(v["k_mesh"], ratio=v["ratio"], name="mesh"),
         Coupling(v["k_gear_hs"], name="gear_hs"),
         Coupling(v["k_hs"], name="hollow_shaft"),
         Coupling(v["k_coupling"], name="coupling"),
         Coupling(v["k_axle"], name="axle")],
        list(NAMES))


def fully_suspended_model(fixed=tuple(FIXED)) -> ChainModel:
    """The parameterisation used to identify the drive: every parameter
    with its physical bounds and source; those named in ``fixed`` are held at
    their stored values, the rest are free (``fixed=()`` frees all of them,
    e.g. for the sensitivity matrix of every parameter)."""
    P = [
        Param("J_rotor", "J", 0, 15.0, 25.0, unit="kg m2", source="PARAMETERS.md 2: 15-25 (EST)"),
        Param("J_pinion", "J", 1, 0.1, 5.0, unit="kg m2", source="PARAMETERS.md 8a: 0.8-1.2 (EST)"),
        Param("J_gear", "J", 2, 2.0, 200.0, unit="kg m2",
              source="PARAMETERS.md 8a: J_gear + J_HS 40-60 (EST)"),
        Param("J_hs_a", "J", 3, 0.2, 100.0, unit="kg m2", source="broad physical bounds"),
        Param("J_hs_b", "J", 4, 0.2, 100.0, unit="kg m2", source="broad physical bounds"),
        Param("J_wheel", "J", WHEEL_INDICES, 60.0, 200.0, unit="kg m2",
              source="PARAMETERS.md 6.1: 75-110, 8a: 120-140 (EST)"),
        Param("ratio", "ratio", MESH_INDEX, 2.5, 5.0, unit="-",
              source="PARAMETERS.md 2: 2.9-3.9, S002 implies 3.9"),
        Param("k_R", "c", K_R_INDEX, 1e6, 1e9, unit="N m/rad", source="broad physical bounds"),
        Param("k_mesh", "c", MESH_INDEX, 1e6, 1e10, unit="N m/rad", source="broad physical bounds"),
        Param("k_gear_hs", "c", 2, 1e6, 1e10, unit="N m/rad", source="broad physical bounds"),
        Param("k_hs", "c", 3, 1e6, 1e10, unit="N m/rad", source="broad physical bounds"),
        Param("k_coupling", "c", 4, 1e4, 1e8, unit="N m/rad",
              source="PARAMETERS.md 6.2: Table 1's 6 Hz forces ~2e5; 8a prefers 1e6-3e6"),
        Param("k_axle", "c", 5, 5.5e6, 1.2e7, unit="N m/rad",
              source="PARAMETERS.md 6.1: 5.5e6-1.2e7"),
    ]
    P = [Param(p.name, p.kind, p.index, p.lower, p.upper,
               FULLY_SUSPENDED[p.name] if p.name in fixed else None, p.unit, p.source)
         for p in P]
    return ChainModel(fully_suspended_drive(), P)
