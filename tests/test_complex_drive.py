"""The complex drive (tracdyn.drives.complex_drive): AsyncMotorDrive with the
6-pole machine on the identified 7-mass chain, one WheelRailContact per
Wheel, the wheelset's share of the train as TrainMass, as 16 co-simulated FMUs.

Checked against independent results computed here: the air-gap torque against
the demand and the current limit (the field-oriented torque formula), the
train's acceleration against the rigid-body balance of the drive with the
Wende/Strahl resistance written out in this file, the stator frequency at the
paper's resonance point (Dybala 2021: f1 = 76 Hz at rotor 154 rad/s,
f_PWM - 3 f1 = mode 5), and the free chain's natural frequencies against the
eigenvalue problem of fully_suspended_drive().
"""
import math
import warnings

import numpy as np
import pytest

from tracdyn.drives import (SIX_POLE_MOTOR, adhesion_loss, complex_drive,
                            fully_suspended_drive)
from tracdyn.master import TopologyError

G = 9.81
RATIO, R_WHEEL = 3.9, 0.575


@pytest.fixture(scope="module")
def fmu_dir(shipped_fmus):
    return shipped_fmus["AsyncMotorDrive"].parent


# ------------------------------------------------------------------ structure
@pytest.mark.parametrize("law, law_id", [("popovici", 2), ("polach", 3), ("kalker", 1)])
def test_the_topology_validates_with_each_contact_law(fmu_dir, law, law_id):
    drive = complex_drive(fmu_dir, law=law, adhesion=adhesion_loss(0.05, 0.3), v0_kmh=40.0)
    plan = drive.validate()
    assert plan.algorithm == "implicit"
    names = set(drive.instances)
    assert len(names) == 16
    assert {"motor", "pinion", "gear", "hs_a", "hs_b", "wheel_a", "wheel_b", "rotor_shaft",
            "mesh", "gear_hs", "hollow_shaft", "coupling", "axle", "contact_a", "contact_b",
            "train"} == names
    chain = fully_suspended_drive()
    # the machine's rotor is the chain's rotor inertia: no second one
    assert drive.values["motor"]["J"] == chain.inertias[0]
    assert "rotor" not in names
    assert drive.instances["wheel_a"].info.name == "Wheel"
    for k in "ab":
        assert drive.values[f"contact_{k}"]["law"] == law_id
    assert drive.values["motor"]["p"] == 3


def test_the_free_chain_variant_validates_without_contacts_and_train(fmu_dir):
    drive = complex_drive(fmu_dir, on_rails=False, k_R_factor=1.5, chain={"J_rotor": 19.9})
    drive.validate()
    assert len(drive.instances) == 13
    assert drive.values["motor"]["J"] == 19.9          # the machine's rotor follows the chain
    assert drive.values["rotor_shaft"]["c"] == pytest.approx(1.5 * fully_suspended_drive()
                                                             .couplings[0].c)


@pytest.mark.parametrize("kwargs, name", [
    ({"v0_kmh": -1.0}, "v0_kmh"),
    ({"speed_range_kmh": (-5.0, 50.0)}, "speed_range_kmh"),
    ({"speed_range_kmh": (80.0, 40.0)}, "speed_range_kmh"),
    ({"speed_range_kmh": (0.0, -10.0)}, "speed_range_kmh"),
    ({"adhesion": 1.6}, "adhesion"),
    ({"adhesion": -0.1}, "adhesion"),
    ({"adhesion": [(0.0, 1.0), (0.1, 1.7)]}, "adhesion"),
    ({"adhesion": lambda t: 2.0}, "adhesion"),
    ({"adhesion": (0.5, 1.0)}, "adhesion"),
    ({"M_ref": [(0.0, 1e3), (0.1, float("nan"))]}, "M_ref"),
    ({"adhesion_b": -0.5}, "adhesion_b"),
    ({"k_R_factor": 0.0}, "k_R_factor"),
    ({"k_R_factor": -0.8}, "k_R_factor"),
    ({"law": "coulomb"}, "law"),
    ({"inverter": "pwm"}, "inverter"),
    ({"machine": {"J": 20.0}}, "J"),
])
def test_bad_values_are_refused_before_any_fmu_is_read(tmp_path, kwargs, name):
    # the FMU folder does not exist: reading an FMU would fail differently
    with pytest.raises(TopologyError, match=rf"\b{name}\b"):
        complex_drive(tmp_path / "no-fmus-here", **kwargs)


def test_a_function_of_time_leaving_the_adhesion_range_is_refused_when_it_does(fmu_dir):
    """A function can only be checked at the start before the run; afterwards
    each value it gives is checked, and one outside 0..1.5 stops the run."""
    drive = complex_drive(fmu_dir, v0_kmh=30.0, adhesion=lambda t: 1.0 if t < 1e-3 else 1.8)
    with pytest.raises(ValueError, match=r"adhesion\(0\.001\) = 1\.8 outside \[0\.0, 1\.5\]"):
        drive.simulate(3e-3, ["train.v"], progress=False)


# ------------------------------------------------------------------ short runs
def resistance(v, m_loco=87.0e3 / 4, m_train=1600.0e3 / 4, F_loco2=6000.0 / 4):
    """Wende locomotive + Strahl-type consist (TrainMass formula 1 defaults:
    2.5 per mille, 6 kN at 100 km/h + 15 km/h; 1.4 and 3.9 per mille), for the
    wheelset's quarter of the 87 t + 1600 t train [N], faded out below
    v_eps = 0.1 m/s by v / sqrt(v^2 + v_eps^2)."""
    kmh = 3.6 * v
    return (2.5e-3 * m_loco * G + F_loco2 * ((kmh + 15.0) / 100) ** 2
            + m_train * G * (1.4e-3 + 3.9e-3 * (kmh / 100) ** 2)) * v / np.sqrt(v ** 2 + 0.01)


def short_run(fmu_dir, stop=0.1, **kwargs):
    drive = complex_drive(fmu_dir, inverter="averaged", **kwargs)
    out = ["motor.M", "motor.w", "motor.f1", "motor.i_1q", "train.v", "train.a",
           "train.F_traction", "train.F_resistance", "contact_a.F", "contact_b.F",
           "contact_a.creep", "wheel_a.rail.w"]
    df = drive.simulate(stop, out, progress=False)
    assert df.attrs["status"] == "completed", df.attrs["message"]
    return drive, df


@pytest.mark.parametrize("demand, v_kmh", [(8000.0, 50.0), (SIX_POLE_MOTOR["M_corner"], 20.0)])
def test_short_run_torque_follows_the_demand_and_the_train_accelerates(fmu_dir, demand, v_kmh):
    """0.1 s at a 25 us step, averaged inverter, implicit algorithm (the 2403 Hz
    mode within 0.6 %). The air-gap torque holds the demand within 0.2 %; the
    train accelerates as the rigid-body balance of the drive predicts,
    a = (i M / r - R(v)) / (m_eff + J_drive / r^2) with J_drive the chain's
    inertias referred to the wheel, within 0.1 %; the train's acceleration is
    (sum of the two contact forces - resistance) / m_eff to 1e-6."""
    drive, df = short_run(fmu_dir, M_ref=demand, v0_kmh=v_kmh)
    late = df.index.values > 0.05
    M = df["motor.M"].values[late]
    assert np.mean(M) == pytest.approx(demand, rel=2e-3)
    assert np.std(M) < 2e-3 * demand

    chain = fully_suspended_drive()
    n = np.array([RATIO, RATIO, 1, 1, 1, 1, 1])
    J_drive = float(np.sum(np.array(chain.inertias) * n ** 2))
    m_eff = 1.09 * 87.0e3 / 4 + 1.04 * 1600.0e3 / 4
    v = df["train.v"].values[late]
    a_pred = (RATIO * np.mean(M) / R_WHEEL - resistance(np.mean(v))) / \
        (m_eff + J_drive / R_WHEEL ** 2)
    a = df["train.a"].values[late]
    assert np.mean(a) == pytest.approx(a_pred, rel=1e-3)
    # the speed grows at that rate (the train FMU integrates what it reports)
    t = df.index.values[late]
    assert np.polyfit(t, v, 1)[0] == pytest.approx(a_pred, rel=1e-3)

    forces = df["contact_a.F"].values + df["contact_b.F"].values
    assert np.allclose(df["train.F_traction"].values, forces, rtol=1e-9)
    assert np.allclose(df["train.F_resistance"].values, resistance(df["train.v"].values),
                       rtol=1e-9)
    assert np.allclose(df["train.a"].values,
                       (forces - df["train.F_resistance"].values) / m_eff, rtol=1e-6, atol=1e-9)
    # traction: the wheel turns faster than it rolls
    assert np.all(df["contact_a.creep"].values[late] > 0)
    assert np.all(df["wheel_a.rail.w"].values * R_WHEEL > df["train.v"].values)


@pytest.mark.parametrize("law", ["popovici", "polach", "kalker"])
@pytest.mark.parametrize("v_kmh", [0.0, 50.0])
def test_the_steady_start_has_no_start_up_transient(fmu_dir, law, v_kmh):
    """steady_start: the machine magnetised at the demand's currents, the chain
    twisted by the quasi-static torque, the wheels at the creep of the
    quasi-static contact force (each law inverted in tracdyn.drives): over 20 ms
    the air-gap torque, the coupling torque and the contact forces stay within
    0.1 %, and each
    contact's initial force is the quasi-static share of the wheel torque,
    F = m_eff r alpha / 2 with alpha = i M / (J_drive + m_eff r^2)."""
    drive = complex_drive(fmu_dir, law=law, v0_kmh=v_kmh)
    df = drive.simulate(0.02, ["motor.M", "coupling.flange_b.tau", "contact_a.F",
                               "contact_b.F"], progress=False)
    assert df.attrs["status"] == "completed", df.attrs["message"]
    for col in df.columns:
        x = df[col].values
        assert np.ptp(x) < 1e-3 * abs(x[0]), col
    chain = fully_suspended_drive()
    n = np.array([RATIO, RATIO, 1, 1, 1, 1, 1])
    J_drive = float(np.sum(np.array(chain.inertias) * n ** 2))
    m_eff = 1.09 * 87.0e3 / 4 + 1.04 * 1600.0e3 / 4
    alpha = RATIO * SIX_POLE_MOTOR["M_corner"] / (J_drive + m_eff * R_WHEEL ** 2)
    assert df["contact_a.F"].values[0] == pytest.approx(m_eff * R_WHEEL * alpha / 2, rel=1e-3)


def test_the_switching_inverter_gives_the_same_mean_torque_with_its_pwm_ripple(fmu_dir):
    """Switching mode (800 Hz carrier): the mean air-gap torque over 0.1 s (80
    carrier periods) within 1 % of the demand, the torque ripple there, and the
    train acceleration within 1 % of the averaged run's."""
    demand = 9000.0
    drives = {mode: complex_drive(fmu_dir, inverter=mode, M_ref=demand, v0_kmh=50.0)
              for mode in ("switching", "averaged")}
    runs = {mode: d.simulate(0.1, ["motor.M", "train.a"], progress=False)
            for mode, d in drives.items()}
    sw, av = runs["switching"], runs["averaged"]
    assert sw.attrs["status"] == "completed", sw.attrs["message"]
    assert np.mean(sw["motor.M"]) == pytest.approx(demand, rel=0.01)
    assert np.std(sw["motor.M"]) > 0.05 * demand > 100 * np.std(av["motor.M"])
    assert np.mean(sw["train.a"]) == pytest.approx(np.mean(av["train.a"]), rel=0.01)


def test_a_sudden_loss_of_adhesion_passes_the_peak_of_the_popovici_curve(fmu_dir):
    """adhesion_loss(0.01 s, to 0.3, 2 ms ramp) at 50 km/h with the corner
    torque: before it mu = F/Q is steady; after it mu never exceeds the reduced
    peak 0.3 mu_max = 0.3 * 0.435, reaches it, and the creep runs past the
    peak's creep exp(b) % = exp(1.15) % (Popovici's law): the wheelset slips."""
    drive = complex_drive(fmu_dir, v0_kmh=50.0, adhesion=adhesion_loss(0.01, 0.3, ramp=2e-3))
    df = drive.simulate(0.04, ["contact_a.mu", "contact_b.mu", "contact_a.creep",
                               "contact_b.creep"], progress=False)
    assert df.attrs["status"] == "completed", df.attrs["message"]
    t = df.index.values
    peak_mu, peak_creep = 0.3 * 0.435, math.exp(1.15) / 100
    before, after = t < 0.01, t > 0.012
    for k in "ab":
        mu, creep = df[f"contact_{k}.mu"].values, df[f"contact_{k}.creep"].values
        assert np.ptp(mu[before]) < 1e-3 * np.mean(mu[before])
        assert np.mean(mu[before]) > 1.5 * peak_mu               # more than the wet rail holds
        assert np.max(mu[after]) <= peak_mu * (1 + 1e-6)
        assert np.max(mu[after]) == pytest.approx(peak_mu, rel=1e-3)
        assert np.max(creep[after]) > 2 * peak_creep
        assert mu[-1] < 0.95 * peak_mu                           # on the falling branch


def test_the_current_limit_caps_the_torque_at_the_corner_torque(fmu_dir):
    """Above the limit the drive gives 3/2 p Lh/L2 psi_rN sqrt(I_max^2 - i_d^2)
    with i_d = psi_rN / Lh: the corner torque 10.1 kN.m (6.4 MW / 4 / 158 rad/s)
    plus the 2 % margin of I_max. At the limit the d current and the flux swing
    by up to 0.7 % for some 0.1 s (the 10 Hz flux loop), hence 1 %."""
    m = SIX_POLE_MOTOR
    Lh, L2, psi = m["Lh"], m["Lh"] + m["L2s"], m["psi_rN"]
    i_d = psi / Lh
    M_limit = 1.5 * m["p"] * Lh / L2 * psi * math.sqrt(m["I_max"] ** 2 - i_d ** 2)
    corner = 6.4e6 / 4 / (84.0 / 3.6 / R_WHEEL * RATIO)
    assert M_limit == pytest.approx(corner, rel=0.03)
    _, df = short_run(fmu_dir, stop=0.1, M_ref=15000.0, v0_kmh=30.0)
    M = df["motor.M"].values
    assert np.mean(M) == pytest.approx(M_limit, rel=0.01)
    assert np.all(np.abs(M / M_limit - 1) < 0.02)


def test_the_machine_runs_at_76_hz_at_the_papers_resonance_point(fmu_dir):
    """Dybala 2021: the pinion resonance at 572 Hz = f_PWM - 3 f1 with f1 = 76 Hz at
    rotor 154 rad/s (3 pole pairs, slip about 3 %), i.e. the chain's mode 5."""
    v_kmh = 154.0 / RATIO * R_WHEEL * 3.6
    _, df = short_run(fmu_dir, stop=0.03, v0_kmh=v_kmh)
    late = df.index.values > 0.01
    f1 = np.mean(df["motor.f1"].values[late])
    w = np.mean(df["motor.w"].values[late])
    assert w == pytest.approx(154.0, rel=0.01)              # the creep adds 0.6 %
    f_slip = f1 - 3 * w / (2 * math.pi)                     # at the corner torque
    assert f_slip == pytest.approx(76.0 - 3 * 154.0 / (2 * math.pi), rel=0.02)
    f1_at_154 = f1 - 3 * (w - 154.0) / (2 * math.pi)
    assert f1_at_154 == pytest.approx(76.0, abs=0.1)
    assert 0.025 < f_slip / f1_at_154 < 0.035               # slip about 3 %
    f5 = fully_suspended_drive().natural_frequencies()[0][4]
    assert 800.0 - 3 * f1_at_154 == pytest.approx(f5, rel=0.005)


@pytest.mark.parametrize("k_R_factor", [1.0, 1.5])
def test_the_co_simulated_free_chain_has_the_natural_frequencies_of_the_drive(fmu_dir,
                                                                             k_R_factor):
    """Contact and train removed (on_rails=False), the machine magnetised at zero
    torque demand: a free response with every elastic mode excited has, mode by
    mode, the undamped frequencies of fully_suspended_drive(k_R_factor) within 1 %
    (the rotor inertia is the machine's: a second one would move modes 5 and 7)."""
    chain = fully_suspended_drive(k_R_factor)
    f_ref, V = chain.natural_frequencies()
    w0 = V[:, 1:] @ np.ones(6)
    drive = complex_drive(fmu_dir, on_rails=False, M_ref=0.0, step_size=2e-5,
                          k_R_factor=k_R_factor)
    speed_vars = ["motor.machine.w"] + [f"{n}.w" for n in chain.names[1:]]
    for var, w in zip(speed_vars, w0):
        drive.set_value(var, float(w))
    out = ["motor.w"] + [f"{n}.w" for n in chain.names[1:]]
    df = drive.simulate(0.4, out, progress=False)
    assert df.attrs["status"] == "completed", df.attrs["message"]
    f = chain.frequencies_from_response(df.index.values, df[out].values)
    print("co-simulated / eigenvalue frequencies - 1:", f[1:] / f_ref[1:] - 1)
    assert np.all(np.abs(f[1:] / f_ref[1:] - 1) < 0.01), (f, f_ref)
