"""tracdyn.analysis.spectrum on synthetic signals whose lines are known by
construction (a mean, sines of chosen frequencies and amplitudes, noise),
and the PWM torque families against the rule m f_PWM + 3k f1, m + k even,
derived independently here from the sequence of the voltage sidebands."""
import numpy as np
import pytest

from tracdyn.analysis.spectrum import (amplitude_spectrum, check_uniform, classify_lines,
                                       family_label, spectral_lines, torque_harmonic_families)

FS = 20000.0                              # Hz
T = 0.8                                   # s -> bin 1.25 Hz
MEAN = 1000.0                             # e.g. N m
# frequency [Hz], amplitude [N m], phase: off-bin on purpose (fractions .1 .. .5 of a bin)
LINES = [(138.4, 1040.0, 0.3), (572.0 + 0.45 * 1.25, 80.0, 1.1), (800.0 + 0.2 * 1.25, 550.0, 2.0),
         (1027.9, 30.0, -0.7), (1600.0 + 0.5 * 1.25, 200.0, 0.4), (2461.3, 15.0, 2.9)]
NOISE = 2.0                               # N m rms, white


def signal(seed=0, lines=LINES, mean=MEAN, noise=NOISE, fs=FS, T=T):
    t = np.arange(int(round(fs * T))) / fs
    y = mean + sum(A * np.cos(2 * np.pi * f * t + ph) for f, A, ph in lines)
    return t, y + np.random.default_rng(seed).normal(0.0, noise, t.size)


# ------------------------------------------------------------ amplitude spectrum
@pytest.mark.parametrize("window, rel", [("hann", 1e-9), ("boxcar", 1e-9), ("flattop", 1e-9),
                                         (("kaiser", 8.0), 1e-6)])
def test_a_sine_on_a_bin_reads_its_amplitude(window, rel):
    """Cosine-sum windows have exact zeros at the other bins; Kaiser leaks
    its sidelobes (about -60 dB) from the other line."""
    t = np.arange(4000) / 4000.0              # bin 1 Hz
    y = 5.0 + 3.0 * np.cos(2 * np.pi * 250.0 * t + 0.4) + 0.7 * np.sin(2 * np.pi * 1000 * t)
    s = amplitude_spectrum(t, y, window=window)
    assert s.bin_hz == pytest.approx(1.0, rel=1e-12)
    assert s.freq_hz[250] == pytest.approx(250.0, rel=1e-12)
    assert s.amplitude[250] == pytest.approx(3.0, rel=rel)
    assert s.amplitude[1000] == pytest.approx(0.7, rel=rel)
    assert s.mean == pytest.approx(5.0, rel=1e-12)
    assert s.amplitude[0] == pytest.approx(0.0, abs=3 * rel)
    kept = amplitude_spectrum(t, y, window=window, remove_mean=False)
    assert kept.amplitude[0] == pytest.approx(5.0, rel=rel)
    assert kept.amplitude[250] == pytest.approx(3.0, rel=rel)


def test_nyquist_and_parseval_with_boxcar():
    n = 64
    t = np.arange(n) * 1e-3
    y = 2.0 * np.cos(np.pi * np.arange(n))          # a sine at the Nyquist frequency, amplitude 2
    s = amplitude_spectrum(t, y, window=None)
    assert s.freq_hz[-1] == pytest.approx(500.0)
    assert s.amplitude[-1] == pytest.approx(2.0, rel=1e-12)
    # Parseval (rectangular window): mean square = sum of A_i^2 / 2 (A_N^2 at Nyquist)
    y = np.random.default_rng(3).normal(size=n)
    s = amplitude_spectrum(t, y, window="boxcar")
    ms = np.mean((y - y.mean()) ** 2)
    assert ms == pytest.approx(np.sum(s.amplitude[1:-1] ** 2) / 2 + s.amplitude[-1] ** 2,
                               rel=1e-12)


def test_non_uniform_time_is_refused_with_the_largest_deviation():
    t = np.arange(1000) * 1e-4
    t[500] += 3e-6
    y = np.ones_like(t)
    with pytest.raises(ValueError, match=r"not uniformly sampled.*deviates by 3e-06 s"):
        amplitude_spectrum(t, y)
    with pytest.raises(ValueError, match="strictly increasing"):
        check_uniform(np.array([0.0, 1.0, 1.0, 2.0]))
    # rounding of accumulated steps is accepted
    t2 = np.cumsum(np.full(1000, 1e-4))
    assert check_uniform(t2) == pytest.approx(1e-4, rel=1e-9)


def test_bad_arguments_are_refused():
    t = np.arange(100) * 1e-3
    with pytest.raises(ValueError, match="same length"):
        amplitude_spectrum(t, np.ones(99))
    with pytest.raises(ValueError, match="unknown window 'nowindow'"):
        amplitude_spectrum(t, np.ones(100), window="nowindow")
    with pytest.raises(ValueError, match="zero mean"):
        spectral_lines(t, np.sin(2 * np.pi * 50 * t))
    with pytest.raises(ValueError, match="min_relative"):
        spectral_lines(t, 1 + np.sin(2 * np.pi * 50 * t), min_relative=-1)
    with pytest.raises(ValueError, match="non-finite"):
        amplitude_spectrum(t, np.full(100, np.nan))


# ------------------------------------------------------------ spectral lines
@pytest.mark.parametrize("window", ["hann", "flattop", ("kaiser", 8.0)])
@pytest.mark.parametrize("seed", [0, 1])
def test_lines_recovered_to_a_fraction_of_a_bin_and_1_percent(window, seed):
    t, y = signal(seed)
    bin_hz = 1 / T
    lines = spectral_lines(t, y, min_relative=0.01, window=window)
    assert len(lines) == len(LINES)                    # no spurious line above 1 % of the mean
    for line, (f, A, _) in zip(lines, LINES):
        assert abs(line["freq_hz"] - f) < 0.05 * bin_hz
        assert line["amplitude"] == pytest.approx(A, rel=0.01)
        assert line["percent_of_mean"] == pytest.approx(100 * A / MEAN, rel=0.01)
        assert line["percent_of_reference"] == pytest.approx(line["percent_of_mean"], rel=1e-12)


def test_hann_interpolation_is_exact_for_a_clean_sine():
    """Off-bin by a known fraction: the closed form d = (2 r - 1) / (1 + r) of
    the Hann kernel (large-N limit) holds to the 1/N^2 error of that limit."""
    n, fs = 8192, 8192.0
    t = np.arange(n) / fs
    for frac in (0.0, 0.13, 0.37, 0.5, 0.71):
        f = 900.0 + frac
        y = 10.0 + 2.5 * np.cos(2 * np.pi * f * t + 0.2)
        (line,) = spectral_lines(t, y, min_relative=0.05)
        assert line["freq_hz"] == pytest.approx(f, abs=1e-3)
        assert line["amplitude"] == pytest.approx(2.5, rel=1e-4)
        # the Hann closed form from the two largest bins
        s = amplitude_spectrum(t, y)
        k = line["bin"]
        side = 1 if s.amplitude[k + 1] >= s.amplitude[k - 1] else -1
        r = s.amplitude[k + side] / s.amplitude[k]
        d = (2 * r - 1) / (1 + r)
        assert line["freq_hz"] == pytest.approx((k + side * d) * s.bin_hz, abs=2e-3)


def test_threshold_reference_band_and_max_lines():
    t, y = signal(0)
    # 5 % of the mean: the 3 % and 1.5 % lines drop out
    big = spectral_lines(t, y, min_relative=0.05)
    assert [round(L["freq_hz"]) for L in big] == [138, 573, 800, 1601]
    # against a nominal 2000 N m instead of the mean: 2 % of it = 40 N m
    nom = spectral_lines(t, y, min_relative=0.02, reference=2000.0)
    assert [round(L["freq_hz"]) for L in nom] == [138, 573, 800, 1601]
    assert nom[0]["percent_of_reference"] == pytest.approx(100 * 1040 / 2000, rel=0.01)
    band = spectral_lines(t, y, min_relative=0.01, f_min=500, f_max=1100)
    assert [round(L["freq_hz"]) for L in band] == [573, 800, 1028]
    top2 = spectral_lines(t, y, min_relative=0.01, max_lines=2)
    assert [round(L["freq_hz"]) for L in top2] == [138, 800]


def test_no_line_in_pure_noise():
    t, y = signal(5, lines=[], noise=2.0)
    assert spectral_lines(t, y, min_relative=0.01) == []


# ------------------------------------------------------------ PWM families
def torque_lines_from_voltage_sidebands(f_pwm, f1, m_max, n_max):
    """Independent route: the voltage sidebands m f_PWM + n f1 (m + n odd) of
    carrier PWM, their sequence from the phase shift n 2 pi/3 of phase b, and
    the torque each makes against the fundamental flux (positive sequence:
    f_h - f1, negative: f_h + f1 in the frame of the field; zero sequence:
    none)."""
    out = set()
    for m in range(1, m_max + 1):
        for n in range(-n_max, n_max + 1):
            if (m + n) % 2 == 0:
                continue
            seq = n % 3                                      # 1: positive, 2: negative, 0: zero
            if seq == 0:
                continue
            shift = -1 if seq == 1 else +1
            out.add((m, n + shift))
    return out


def test_families_follow_from_the_voltage_sidebands():
    fam = torque_harmonic_families(800.0, 76.0, m_max=3, k_max=3, low_order=False)
    got = {(F["m"], F["n_f1"]) for F in fam}
    expected = {(m, n) for m, n in torque_lines_from_voltage_sidebands(800.0, 76.0, 3, 12)
                if abs(n) <= 9}
    assert got == expected
    for F in fam:
        assert (F["m"] + F["k"]) % 2 == 0
        assert F["freq_hz"] == pytest.approx(abs(F["m"] * 800.0 + F["n_f1"] * 76.0), rel=1e-15)


def test_families_at_800_hz_and_76_hz():
    fam = torque_harmonic_families(800.0, 76.0, m_max=3, k_max=3)
    by_label = {F["family"]: F for F in fam}
    assert by_label["f_PWM - 3 f1"]["freq_hz"] == pytest.approx(572.0)
    assert (by_label["f_PWM - 3 f1"]["m"], by_label["f_PWM - 3 f1"]["k"]) == (1, -1)
    assert by_label["2 f_PWM + 6 f1"]["freq_hz"] == pytest.approx(1600 + 456)
    assert by_label["6 f1"]["freq_hz"] == pytest.approx(456.0)
    assert by_label["2 f_PWM"]["freq_hz"] == pytest.approx(1600.0)
    # m + k odd lines are not carrier families: f_PWM itself, f_PWM +- 6 f1, 3 f_PWM, 2 f_PWM +- 3 f1
    for m, k in [(1, 0), (1, 2), (1, -2), (3, 0), (2, 1), (2, -1)]:
        assert family_label(m, k) not in by_label
        assert all(abs(F["freq_hz"] - (m * 800 + 3 * k * 76)) > 1.0 for F in fam)
    assert all((F["m"] + F["k"]) % 2 == 0 for F in fam)
    assert [F["family"] for F in fam if F["m"] == 0] == ["6 f1"]
    low = torque_harmonic_families(800.0, 76.0, m_max=0, k_max=1, low_order=3)
    assert [(F["family"], F["freq_hz"], F["m"], F["k"]) for F in low] == \
        [("6 f1", 456.0, 0, 2), ("12 f1", 912.0, 0, 4), ("18 f1", 1368.0, 0, 6)]
    assert [F["family"] for F in torque_harmonic_families(800.0, 76.0, 1, 1)] == \
        ["6 f1", "f_PWM - 3 f1", "f_PWM + 3 f1"]
    assert all(F["m"] > 0 for F in torque_harmonic_families(800.0, 76.0, 2, 3, low_order=False))
    assert len(torque_harmonic_families(800, 76, 3, 3, f_max=1000)) == \
        sum(F["freq_hz"] <= 1000 for F in fam)


def test_family_arguments_refused():
    with pytest.raises(ValueError, match="f_pwm"):
        torque_harmonic_families(0.0, 50.0)
    with pytest.raises(ValueError, match="f1"):
        torque_harmonic_families(800.0, -1.0)
    with pytest.raises(ValueError, match="k_max"):
        torque_harmonic_families(800.0, 50.0, k_max=1.5)
    with pytest.raises(ValueError, match="low_order"):
        torque_harmonic_families(800.0, 50.0, low_order=-2)


# ------------------------------------------------------------ classification
def test_classification_of_a_synthetic_set():
    f_pwm, f1 = 800.0, 76.0
    fam = torque_harmonic_families(f_pwm, f1, m_max=2, k_max=3)
    # measured lines: the family lines shifted by less than the tolerance, and two strangers
    measured = [{"freq_hz": 572.3, "amplitude": 8.0}, {"freq_hz": 1027.8, "amplitude": 3.0},
                {"freq_hz": 456.1}, {"freq_hz": 1600.0}, 2055.6, {"freq_hz": 138.0},
                {"freq_hz": 700.0}]
    out = classify_lines(measured, fam, tol_hz=1.0)
    assert [r["family"] for r in out] == ["f_PWM - 3 f1", "f_PWM + 3 f1", "6 f1", "2 f_PWM",
                                          "2 f_PWM + 6 f1", None, None]
    assert out[0]["amplitude"] == 8.0                         # the line's own keys kept
    assert out[0]["deviation_hz"] == pytest.approx(0.3)
    assert out[0]["family_freq_hz"] == pytest.approx(572.0)
    assert out[4]["freq_hz"] == 2055.6
    assert out[5]["deviation_hz"] is None
    # a tighter tolerance drops the 0.3 Hz deviation
    assert classify_lines([572.3], fam, tol_hz=0.2)[0]["family"] is None
    with pytest.raises(ValueError, match="tol_hz"):
        classify_lines([572.3], fam, tol_hz=0)


def test_lines_of_a_synthetic_pwm_torque_are_classified():
    """End to end: a torque with lines at chosen family frequencies (and one
    non-family line) -> spectral_lines -> classify_lines."""
    f_pwm, f1 = 800.0, 76.3
    chosen = [(1, -1, 60.0), (1, 1, 40.0), (2, 0, 25.0), (2, -2, 12.0), (0, 2, 9.0)]
    lines = [(abs(m * f_pwm + 3 * k * f1), A, 0.1 * i) for i, (m, k, A) in enumerate(chosen)]
    lines.append((1234.5, 20.0, 0.0))
    t, y = signal(2, lines=lines, mean=1000.0, noise=1.0)
    found = spectral_lines(t, y, min_relative=0.005)
    out = classify_lines(found, torque_harmonic_families(f_pwm, f1, 3, 3), tol_hz=0.5 / T)
    labels = {round(r["freq_hz"]): r["family"] for r in out}
    for m, k, _ in chosen:
        assert labels[round(abs(m * f_pwm + 3 * k * f1))] == family_label(m, k)
    (stranger,) = [r for r in out if abs(r["freq_hz"] - 1234.5) < 0.5]
    assert stranger["family"] is None
    assert len(out) == len(lines)
