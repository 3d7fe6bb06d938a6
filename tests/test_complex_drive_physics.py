"""Physics of the complex drive (tracdyn.drives.complex_drive) in short runs,
against independent results computed here:

1. The pinion resonance of Dybala 2021 ("The electromagnetically excited
   resonance of the pinion in fully-suspended drive of a locomotive"): with the
   switching inverter (800 Hz carrier) the air-gap torque carries a line at
   f_PWM - 3 f1; at the rotor speed where that line meets the chain's fifth
   natural frequency f5 (the rotor shaft against the gear, 572.8 Hz) the
   rotor-shaft (pinion) torque has a far larger line at f5 than in the same run
   10 % lower in speed, where the line lies at about 595 Hz, off the mode. The
   resonance speed is computed here from the chain's eigenvalue problem and the
   field-oriented machine: f1 = p w / 2 pi + f_slip, with the rotor-flux slip
   frequency f_slip = R2 M / (1.5 p psi^2) / 2 pi.

2. The falling branch of the creep-force law (Popovici, Dybala 2021 eq. 5,
   with the WheelRailContact's floor beyond the peak) as negative damping: at a
   creep beyond the peak each contact adds d = dF/dv_slip r^2 < 0 at its wheel
   (dF/dv_slip = dF/ds / v_ref from the law written out here). The wheelset
   mode (the wheels against each other over the axle, with the rest of the
   chain, the contacts' coupling to the train and the train's mass) of that
   linearised system grows at the rate -Re(lambda); the axle torque of a short
   run from that operating point, the mode kicked by opposite wheel speeds,
   grows at that rate within 5 % (a damped-sine fit).
"""
import math
import warnings

import numpy as np
import pytest
import scipy.signal

from tracdyn.analysis.modes import damped_modes
from tracdyn.analysis.signals import fit_damped_sine
from tracdyn.analysis.spectrum import amplitude_spectrum, spectral_lines
from tracdyn.drives import SIX_POLE_MOTOR, complex_drive, fully_suspended_drive

RATIO, R_WHEEL, F_PWM = 3.9, 0.575, 800.0
CHAIN = fully_suspended_drive()
F_NAT = np.sort(CHAIN.natural_frequencies()[0])
F5 = float(F_NAT[4])                       # rotor shaft against the gear, 572.8 Hz


@pytest.fixture(scope="module")
def fmu_dir(shipped_fmus):
    return shipped_fmus["AsyncMotorDrive"].parent


def run(drive, stop, outputs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        df = drive.simulate(stop, outputs, progress=False)
    assert df.attrs["status"] == "completed", df.attrs["message"]
    return df


# ------------------------------------------------------------------ 1. resonance
def slip_hz(M):
    """Slip frequency of the rotor-flux-oriented machine at torque M [Hz]:
    w_slip = R2 i_q Lh / (L2 psi) with i_q = M L2 / (1.5 p Lh psi)."""
    m = SIX_POLE_MOTOR
    return m["R2"] * M / (1.5 * m["p"] * m["psi_rN"] ** 2) / (2 * math.pi)


def resonance_rotor_speed(M):
    """Rotor speed [rad/s] where f_PWM - 3 f1 = f5 (below the base speed)."""
    f1 = (F_PWM - F5) / 3
    return 2 * math.pi * (f1 - slip_hz(M)) / SIX_POLE_MOTOR["p"]


RES_STOP, RES_SKIP = 0.5, 0.1              # 0.5 s runs, the first 0.1 s left out


def drive_at_rotor_speed(fmu_dir, w_rotor, M, **kwargs):
    """The complex drive started steady with its rotor at ``w_rotor``: the train
    speed without creep, corrected for the start creep the drive computes
    (a fixed-point iteration on the topology's start value; no run)."""
    v_kmh = w_rotor / RATIO * R_WHEEL * 3.6
    for _ in range(3):
        drive = complex_drive(fmu_dir, M_ref=M, v0_kmh=v_kmh, **kwargs)
        v_kmh *= w_rotor / drive.values["motor"]["machine.w"]
    return complex_drive(fmu_dir, M_ref=M, v0_kmh=v_kmh, **kwargs)


def pinion_spectrum(fmu_dir, w_rotor, M):
    drive = drive_at_rotor_speed(fmu_dir, w_rotor, M, inverter="switching", step_size=3.2e-5)
    assert drive.values["motor"]["machine.w"] == pytest.approx(w_rotor, rel=1e-5)
    df = run(drive, RES_STOP, ["rotor_shaft.tau", "motor.f1", "motor.w"])
    keep = df.index.values >= RES_SKIP - 1e-12
    t, tau = df.index.values[keep], df["rotor_shaft.tau"].values[keep]
    return t, tau, float(df["motor.f1"].values[keep].mean()), float(df["motor.w"].mean())


def line_near(lines, f, tol):
    near = [L for L in lines if abs(L["freq_hz"] - f) <= tol]
    return max(near, key=lambda L: L["amplitude"]) if near else None


def test_pwm_sideband_on_mode_5_resonates_in_the_pinion_torque(fmu_dir):
    """Corner torque 10.1 kN.m, switching inverter, implicit at 32 us (the 2403 Hz
    mode within 1 %, f5 within 0.06 %: (omega h)^2 / 24), 0.5 s from a
    steady start at the resonance rotor speed (153.4 rad/s, 81 km/h with creep) and at
    90 % of it; spectrum of the rotor-shaft torque over 0.1..0.5 s (2.5 Hz bins).
    The chain has no damping: at resonance the line grows with time, so its
    amplitude depends on the window (here 0.5 s); the comparison does not."""
    M = SIX_POLE_MOTOR["M_corner"]
    w_res = resonance_rotor_speed(M)
    assert 152.0 < w_res < 155.0                  # Dybala 2021: 154 rad/s, f1 76 Hz
    runs = {}
    for label, w in (("resonance", w_res), ("detuned", 0.9 * w_res)):
        t, tau, f1, w_mean = pinion_spectrum(fmu_dir, w, M)
        lines = spectral_lines(t, tau, min_relative=0.002, reference=M, f_min=400.0,
                               f_max=700.0)
        spec = amplitude_spectrum(t, tau)
        band = np.abs(spec.freq_hz - F5) <= 5.0
        runs[label] = dict(f1=f1, w=w_mean, lines=lines, f5_band=float(spec.amplitude[band].max()),
                           sideband=line_near(lines, F_PWM - 3 * f1, 3.0))
        print(label, f"w {w_mean:.2f} rad/s f1 {f1:.2f} Hz f_PWM-3f1 {F_PWM - 3 * f1:.1f} Hz",
              f"f5 band {100 * runs[label]['f5_band'] / M:.1f} %",
              [(round(L['freq_hz'], 1), round(L['percent_of_reference'], 2)) for L in lines])
    res, det = runs["resonance"], runs["detuned"]
    # the stator frequency is the one the machine model predicts (within 0.3 Hz)
    for r in (res, det):
        assert r["f1"] == pytest.approx(SIX_POLE_MOTOR["p"] * r["w"] / (2 * math.pi)
                                        + slip_hz(M), abs=0.3)
    # at resonance the pinion-torque line is the sideband, and it sits on f5
    assert res["sideband"] is not None
    assert res["sideband"]["freq_hz"] == pytest.approx(F5, abs=3.0)
    # detuned, the sideband is off the mode (about 23 Hz above it) ...
    assert F_PWM - 3 * det["f1"] - F5 > 15.0
    # ... and the torque at f5 is far smaller than at resonance
    assert res["f5_band"] > 5.0 * det["f5_band"]
    # the same excitation amplified: the sideband's line itself is larger on the mode
    assert det["sideband"] is not None
    assert res["sideband"]["amplitude"] > 5.0 * det["sideband"]["amplitude"]


# ------------------------------------------------------------------ 2. falling branch
POP = dict(Q=105.0e3, mu_max=0.435, b=1.15, c=9.0, floor=0.4)


def popovici(s, adhesion):
    """Popovici's creep force (Dybala 2021 eq. 5, creep in percent), above the
    peak the WheelRailContact's floor: f + (1 - f) exp(-dev / ((1 - f) c))."""
    dev = (np.log(100 * s) - POP["b"]) ** 2
    f = POP["floor"]
    shape = np.where(100 * s <= math.exp(POP["b"]), np.exp(-dev / POP["c"]),
                     f + (1 - f) * np.exp(-dev / ((1 - f) * POP["c"])))
    return POP["Q"] * adhesion * POP["mu_max"] * shape


def linearised_wheelset_mode(s, v, adhesion, m_eff, v_eps=0.1):
    """The chain (7 inertias) plus the train's translation x [m] (mass m_eff),
    each contact's force linearised: dF = a r dw + b dv with a = dF/ds / v_ref,
    b = dF/ds ds/dv (creep s = (r w - v) / v_ref, v_ref = sqrt(v^2 + v_eps^2)).
    Returns (the damping at each wheel a r^2, the wheelset mode)."""
    h = 1e-7
    dF_ds = (popovici(s + h, adhesion) - popovici(s - h, adhesion)) / (2 * h)
    v_ref = math.hypot(v, v_eps)
    a = dF_ds / v_ref
    b = dF_ds * (-1.0 / v_ref - s * v / v_ref ** 2)
    M, K, C = CHAIN.matrices()
    n = CHAIN.n
    Mx, Kx, Cx = (np.zeros((n + 1, n + 1)) for _ in range(3))
    Mx[:n, :n], Kx[:n, :n], Cx[:n, :n] = M, K, C
    Mx[n, n] = m_eff
    r = R_WHEEL
    for i in (5, 6):                                    # wheel_a, wheel_b
        Cx[i, i] += a * r * r                           # torque -r F on the wheel
        Cx[i, n] += r * b
        Cx[n, i] -= a * r                               # force +F on the train
        Cx[n, n] -= b
    modes = damped_modes(Mx, Cx, Kx, oscillating_only=True)
    # the wheels against each other: the largest share of wheel motion, opposite
    def anti(m):
        sh = m.shape[:n]
        return abs(sh[5] - sh[6]) / (np.abs(sh).max() + 1e-300)
    mode = max(modes, key=anti)
    return a * r * r, mode


def test_falling_branch_grows_the_wheelset_mode_at_the_linearised_rate(fmu_dir):
    """Operating point: 30 km/h, adhesion factor 0.5 (Popovici: peak 22.8 kN
    per wheel at 3.16 % creep), both wheels started at twice the peak creep
    (6.32 %, on the falling branch, F = 21.7 kN each), the torque demand the
    one that accelerates drive and train together at that force (the steady
    start's quasi-static state, made exact by a train without running
    resistance), averaged inverter. The wheelset mode is kicked by +-2e-3 rad/s
    on the wheels. Fit of the axle torque over 0.05..0.5 s, band-passed around
    the mode (zero-phase; a linear filter passes e^(sigma t) unchanged) to
    keep the other chain modes and the slowly unstable common slip out."""
    v_kmh, adhesion = 30.0, 0.5
    s_peak = math.exp(POP["b"]) / 100
    s_op = 2 * s_peak
    F_op = float(popovici(s_op, adhesion))
    no_resistance = {"f_loco0": 0.0, "F_loco2": 0.0, "f_train0": 0.0, "f_train2": 0.0}
    probe = complex_drive(fmu_dir, law="popovici", v0_kmh=v_kmh, adhesion=adhesion,
                          train=no_resistance, steady_start=False)
    data = probe.complex
    n = np.array([RATIO, RATIO, 1, 1, 1, 1, 1])
    J_n = float(n @ np.diag(CHAIN.inertias) @ n)
    # steady_start's quasi-static force F_each = m_eff r alpha / 2 with
    # alpha = i M0 / (J_n + m_eff r^2), solved for M0 at F_each = F_op
    M0 = 2 * F_op * (J_n + data.m_eff * R_WHEEL ** 2) / (RATIO * data.m_eff * R_WHEEL)
    assert M0 < SIX_POLE_MOTOR["M_corner"]              # within the current limit
    drive = complex_drive(fmu_dir, law="popovici", v0_kmh=v_kmh, adhesion=adhesion,
                          train=no_resistance, M_ref=M0, start_creep=s_op)
    kick = 2e-3
    for wheel, sign in (("wheel_a", 1), ("wheel_b", -1)):
        drive.set_value(f"{wheel}.w", drive.values[wheel]["w"] + sign * kick)
    stop = 0.5
    df = run(drive, stop, ["axle.tau", "contact_a.creep", "contact_a.F", "contact_a.dF_ds",
                           "train.v"])
    t = df.index.values
    # the operating point is the intended one
    assert df["contact_a.creep"].values[0] == pytest.approx(s_op + kick * R_WHEEL / (v_kmh / 3.6), rel=1e-3)
    assert df["contact_a.F"].values[0] == pytest.approx(F_op, rel=1e-2)
    d_wheel, mode = linearised_wheelset_mode(s_op, v_kmh / 3.6, adhesion, data.m_eff)
    assert d_wheel < 0                                  # negative damping
    sigma_pred = mode.eigenvalue.real                   # growth rate [1/s]
    assert sigma_pred > 0                               # the linearisation predicts growth
    # the contact's own slope (the FMU's symbolic dF/ds) agrees with the formula
    # written out here, at the creep it starts with
    s0 = df["contact_a.creep"].values[0]
    assert df["contact_a.dF_ds"].values[0] == pytest.approx(
        (popovici(s0 * (1 + 1e-6), adhesion) - popovici(s0 * (1 - 1e-6), adhesion))
        / (2e-6 * s0), rel=1e-4)
    f_mode = mode.frequency_hz
    dt = t[1] - t[0]
    sos = scipy.signal.butter(2, [0.6 * f_mode, 1.6 * f_mode], btype="band", fs=1 / dt,
                              output="sos")
    y = scipy.signal.sosfiltfilt(sos, df["axle.tau"].values - df["axle.tau"].values[0])
    keep = (t >= 0.05) & (t <= stop - 0.05)                 # filter end effects left out
    fit = fit_damped_sine(t[keep], y[keep])
    creep = df["contact_a.creep"].values
    print(f"M0 {M0:.1f} N.m, F_op {F_op:.1f} N, d_wheel {d_wheel:.1f} N.m.s/rad, "
          f"mode {f_mode:.2f} Hz growth {sigma_pred:.3f} 1/s; fit {fit.frequency:.2f} Hz "
          f"growth {-fit.decay:.3f} 1/s rms {fit.rms_residual:.3g} amp {fit.amplitude:.3g}; "
          f"creep {creep.min():.5f}..{creep.max():.5f}")
    assert fit.frequency == pytest.approx(f_mode, rel=0.01)
    assert -fit.decay == pytest.approx(sigma_pred, rel=0.05)
    # the oscillation grew: its amplitude at the end is several times the start's
    assert math.exp(-fit.decay * (t[keep][-1] - t[keep][0])) > 2.0


def test_a_negative_start_creep_is_refused_by_name(tmp_path):
    from tracdyn.master import TopologyError
    with pytest.raises(TopologyError, match=r"\bstart_creep\b"):
        complex_drive(tmp_path / "no-fmus-here", start_creep=-0.01)
