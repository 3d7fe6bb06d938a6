"""Study pinion_resonance (Dybala 2021): the pieces against results computed
here (the machine's slip, the crossing f_PWM - 3 f1 = f5 solved with scipy,
the carrier families from the PWM rule, the rigid-body acceleration), a
reduced run whose summary carries every key, and the full study (slow)."""
import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

import experiments.pinion_resonance as pr
from experiments import study
from experiments.published import RESONANCE_III, TABLE4
from tracdyn.drives import SIX_POLE_MOTOR, fully_suspended_drive

F_PWM, P = 800.0, 3


def slip_hz_at_the_current_limit(w):
    """Field-oriented slip frequency at the current limit (the full-torque
    acceleration), flux weakened as psi_rN w_base / w above w_base."""
    m = SIX_POLE_MOTOR
    Lh, L2 = m["Lh"], m["Lh"] + m["L2s"]
    psi = m["psi_rN"] * min(1.0, m["w_base"] / w)
    i_d = psi / Lh
    i_q = min(math.sqrt(m["I_max"] ** 2 - i_d ** 2), m["M_corner"] / (1.5 * P * Lh / L2 * psi))
    return m["R2"] * Lh / L2 * i_q / psi / (2 * math.pi)


@pytest.fixture(scope="module")
def areas():
    return pr.campbell_study()[2]


def test_area_III_is_mode_5_met_by_f_pwm_minus_3_f1_where_scipy_solves_it(areas):
    f5 = fully_suspended_drive().natural_frequencies()[0][4]
    w = brentq(lambda w: F_PWM - 3 * (P * w / (2 * math.pi) + slip_hz_at_the_current_limit(w))
               - f5, 50.0, 300.0, xtol=1e-10)
    III = next(a for a in areas if a["label"] == "III")
    assert (III["mode"], III["family"]) == (5, "f_PWM - 3 f1")
    assert III["rotor_speed_rad_s"] == pytest.approx(w, rel=1e-6)
    assert III["frequency_hz"] == pytest.approx(f5, rel=1e-9)
    # the paper's point: rotor 154 rad/s, f1 76 Hz
    assert III["rotor_speed_rad_s"] == pytest.approx(RESONANCE_III["rotor_speed_rad_s"], rel=0.01)
    assert III["f1_hz"] == pytest.approx(RESONANCE_III["f1_hz"], abs=0.5)
    assert III["speed_kmh"] == pytest.approx(3.6 * 0.575 * w / 3.9, rel=1e-9)


def test_the_areas_are_one_per_elastic_mode_and_lie_on_their_lines(areas):
    assert [a["label"] for a in areas] == ["I", "II", "III", "IV", "V"]
    assert [a["mode"] for a in areas] == [3, 4, 5, 6, 7]
    modes = fully_suspended_drive().natural_frequencies()[0]
    for a in areas:
        f1 = P * a["rotor_speed_rad_s"] / (2 * math.pi) + \
            slip_hz_at_the_current_limit(a["rotor_speed_rad_s"])
        assert a["f1_hz"] == pytest.approx(f1, rel=1e-9)
        line = {"3 f1": 3 * f1, "f_PWM - 3 f1": F_PWM - 3 * f1, "f_PWM + 3 f1": F_PWM + 3 * f1,
                "2 f_PWM + 6 f1": 2 * F_PWM + 6 * f1}[a["family"]]
        assert line == pytest.approx(modes[a["mode"] - 1], rel=1e-6)
        assert 0 < a["rotor_speed_rad_s"] < 3.9 * 230 / 3.6 / 0.575


def test_k_R_frequencies_follow_table_4():
    rows = pr.k_r_sensitivity({}, run_amplitudes=False)
    assert [r["k_R_percent"] for r in rows] == [t[0] for t in TABLE4]
    for r, (_, f5, f7) in zip(rows, TABLE4):
        assert r["f5_hz"] == pytest.approx(f5, rel=0.01)
        assert r["f7_hz"] == pytest.approx(f7, rel=0.01)
        assert r["f5_amplitude_percent"] is None and r["f7_amplitude_percent"] is None


def test_the_rotor_shaft_damper_gives_mode_5_the_asked_damping_ratio():
    """The damper of the damped variant, put into the chain's damping matrix and
    solved as a state-space eigenproblem here: mode 5's damping ratio within 2 %."""
    chain = fully_suspended_drive()
    M, K, C = chain.matrices()
    e = np.zeros(chain.n)
    e[0], e[1] = 1.0, -1.0                                  # rotor - pinion
    for zeta in (0.005, 0.02):
        Cz = C + pr.rotor_shaft_damping(zeta) * np.outer(e, e)
        n = chain.n
        A = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(M, K), -np.linalg.solve(M, Cz)]])
        lam = np.linalg.eigvals(A)
        lam = lam[lam.imag > 0]
        f5 = chain.natural_frequencies()[0][4]
        i = int(np.argmin(np.abs(np.abs(lam) / (2 * np.pi) - f5)))
        assert -lam[i].real / abs(lam[i]) == pytest.approx(zeta, rel=0.02)


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="sweep_span"):
        pr.run(sweep_span=-1.0)
    with pytest.raises(ValueError, match="steady_time"):
        pr.run(steady_time=0.01)
    with pytest.raises(ValueError, match="zeta"):
        pr.run(zeta=-0.1)


@pytest.fixture(scope="module")
def reduced(shipped_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("pinion")
    s = study.execute(pr, out, fmu_dir=shipped_fmus["AsyncMotorDrive"].parent,
                      steady_time=0.1, sweep_span=0.6, fig22_speeds=0, zeta=0.0)
    return s, out


def test_the_reduced_run_summary_carries_every_key(reduced):
    s, out = reduced
    on_disk = json.loads((out / "summary.json").read_text())
    for key in ("torque_lines", "campbell_crossings", "resonance", "k_R_sweep",
                "torque_lines_paper", "resonance_paper"):
        assert key in on_disk, key
    assert on_disk["torque_lines"]
    for line in on_disk["torque_lines"]:
        assert {"freq_hz", "magnitude_percent", "family"} <= set(line)
    for c in on_disk["campbell_crossings"]:
        assert {"label", "mode", "family", "rotor_speed_rad_s", "f1_hz", "speed_kmh"} <= set(c)
    assert {"freq_hz", "amplitude_percent", "rotor_speed_rad_s", "f1_hz",
            "time_s"} <= set(on_disk["resonance"])
    assert len(on_disk["k_R_sweep"]) == 14
    for r in on_disk["k_R_sweep"]:
        assert {"k_R_percent", "f5_hz", "f5_amplitude_percent", "f7_hz",
                "f7_amplitude_percent"} <= set(r)
        assert r["f5_amplitude_percent"] is None         # the sweep option is off
    for name in ("report.md", "campbell.png", "spectrogram.png", "pinion_torque.png",
                 "torque_spectrum.png", "fig22_harmonics.png", "k_R_sweep.png",
                 "torque_lines.csv", "campbell_crossings.csv"):
        assert (out / name).stat().st_size > 0, name
    assert "573" in (out / "report.md").read_text()


def test_the_reduced_run_lines_are_the_carrier_families_of_the_measured_f1(reduced):
    """The classified lines sit where m f_PWM + 3k f1 (m + k even) puts them for
    the f1 the machine reports, within 2 bins, and the first carrier group shows
    as its two sidebands f_PWM -+ 3 f1, not at f_PWM."""
    s, _ = reduced
    f1, bin_hz = s["steady"]["f1_hz"], s["steady"]["bin_hz"]
    w, M = s["steady"]["rotor_speed_rad_s"], s["steady"]["mean_torque_nm"]
    slip = slip_hz_at_the_current_limit(w) * M / SIX_POLE_MOTOR["M_corner"]   # slip ~ i_q ~ M
    assert f1 == pytest.approx(3 * w / (2 * math.pi) + slip, rel=0.005)
    by_family = {L["family"]: L for L in s["torque_lines"] if L["family"]}
    for fam, f in (("f_PWM - 3 f1", F_PWM - 3 * f1), ("f_PWM + 3 f1", F_PWM + 3 * f1),
                   ("2 f_PWM", 2 * F_PWM)):
        assert fam in by_family, fam
        assert by_family[fam]["freq_hz"] == pytest.approx(f, abs=2 * bin_hz)
    assert all(abs(L["freq_hz"] - F_PWM) > 3 * bin_hz for L in s["torque_lines"])


def test_the_reduced_run_accelerates_at_the_papers_rate(reduced):
    """The light train makes the rotor accelerate at 154 rad/s / 26.9 s (the rigid
    drive at the nominal torque, resistance included) within 6 %: the switching
    drive at the current limit gives a few % less than the corner torque, and the
    rate scales with the torque the run measured."""
    s, _ = reduced
    run = s["resonance"]["run"]
    assert run["rotor_accel_rad_s2"] == pytest.approx(154.0 / 26.9, rel=0.06)
    assert run["mean_air_gap_torque_nm"] == pytest.approx(SIX_POLE_MOTOR["M_corner"], rel=0.05)


@pytest.mark.slow
def test_the_full_study_finds_the_resonance_of_area_III(shipped_fmus, tmp_path):
    s = study.execute(pr, tmp_path, fmu_dir=shipped_fmus["AsyncMotorDrive"].parent)
    r = s["resonance"]
    f5 = fully_suspended_drive().natural_frequencies()[0][4]
    III = next(a for a in s["campbell_crossings"] if a["label"] == "III")
    assert r["freq_hz"] == pytest.approx(f5, rel=0.01)
    assert r["rotor_speed_rad_s"] == pytest.approx(III["rotor_speed_rad_s"], abs=5.0)
    # a resonance at f5, only a forced response at f7
    assert r["amplitude_percent"] > 10 * s["forced_f7"]["amplitude_percent"]
