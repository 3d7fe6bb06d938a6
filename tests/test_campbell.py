"""tracdyn.analysis.campbell against crossings solved by hand: straight
excitation lines through fixed modes (w = f_mode / a), a speed-dependent
mode (a quadratic), and the identified fully-suspended drive against
f_PWM - 3 f1(w) of a 3-pole-pair machine at 3 % slip (the line inverted
analytically)."""
import math

import numpy as np
import pytest

from tracdyn.analysis.campbell import (campbell, f1_of_rotor_speed, harmonic_excitations,
                                       plot_campbell, train_speed_kmh)
from tracdyn.drives import fully_suspended_drive

MODES = np.array([0.0, 6.0, 57.3, 337.0, 572.8])       # Hz
SLOPES = {"a = 2.5": 2.5, "a = 7.3": 7.3}              # Hz per rad/s


def linear(a):
    return lambda w: a * w


def test_straight_lines_cross_fixed_modes_at_f_over_a():
    speeds = np.linspace(0.0, 200.0, 23)                # a coarse grid: brentq does the rest
    res = campbell(MODES, {k: linear(a) for k, a in SLOPES.items()}, speeds)
    got = res.crossings(f_max=3000.0)
    expected = sorted(((f / a, j + 1, label, f) for label, a in SLOPES.items()
                       for j, f in enumerate(MODES) if f > 1.0 and f / a <= 200.0))
    assert len(got) == len(expected)
    for c, (w, mode, label, f) in zip(got, expected):
        assert (c["mode"], c["family"]) == (mode, label)
        assert c["rotor_speed_rad_s"] == pytest.approx(w, rel=1e-9)
        assert c["frequency_hz"] == pytest.approx(f, rel=1e-9)
    # f_max and the 1 Hz floor: the 0 Hz rigid-body mode at standstill is not a crossing
    assert all(c["mode"] != 1 for c in got)
    low = res.crossings(f_max=100.0)
    assert sorted(c["frequency_hz"] for c in low) == pytest.approx([6.0, 6.0, 57.3, 57.3])
    only5 = res.crossings(modes=[5], families=["a = 7.3"])
    assert len(only5) == 1 and only5[0]["rotor_speed_rad_s"] == pytest.approx(572.8 / 7.3,
                                                                              rel=1e-9)


def test_falling_line_and_a_crossing_on_a_grid_point():
    speeds = np.linspace(0.0, 100.0, 11)                # 50 rad/s is a grid point
    res = campbell([0.0, 300.0, 500.0], {"800 - 6 w": lambda w: 800.0 - 6.0 * w}, speeds)
    got = res.crossings()
    assert [c["mode"] for c in got] == [3, 2]
    assert got[0]["rotor_speed_rad_s"] == pytest.approx(50.0, rel=1e-12)
    assert got[1]["rotor_speed_rad_s"] == pytest.approx(500.0 / 6.0, rel=1e-9)


def test_speed_dependent_mode():
    """A mode stiffening with speed, f(w) = f0 + b w^2 [Hz], against f = a w:
    b w^2 - a w + f0 = 0 has the roots (a -+ sqrt(a^2 - 4 b f0)) / (2 b)."""
    f0, b, a = 100.0, 0.01, 3.0

    def modes(w):
        return np.array([0.0, f0 + b * w ** 2, 2 * f0 + 0.5 * w])

    res = campbell(modes, {"3 w": linear(a)}, np.linspace(0.0, 300.0, 31))
    assert res.mode_hz[:, 1] == pytest.approx(f0 + b * res.speeds ** 2)
    disc = math.sqrt(a * a - 4 * b * f0)
    w1, w2 = (a - disc) / (2 * b), (a + disc) / (2 * b)
    w3 = 2 * f0 / (a - 0.5)                             # 2 f0 + 0.5 w = a w
    got = res.crossings()
    assert [(c["mode"], round(c["rotor_speed_rad_s"], 6)) for c in got] == \
        [(2, round(w1, 6)), (3, round(w3, 6)), (2, round(w2, 6))]
    for c, w in zip(got, [w1, w3, w2]):
        assert c["rotor_speed_rad_s"] == pytest.approx(w, rel=1e-9)
        assert c["frequency_hz"] == pytest.approx(a * w, rel=1e-9)


def test_fully_suspended_drive_mode_5_meets_f_pwm_minus_3_f1_near_76_hz():
    """Dybala 2021's resonance area III: mode 5 (about 572 Hz) of the identified
    drive against f_PWM - 3 f1 with f1 = p w / (2 pi (1 - s)), p = 3, s = 3 %."""
    f_pwm, p, slip, r_wheel, ratio = 800.0, 3, 0.03, 0.625, 3.9
    freqs, _ = fully_suspended_drive().natural_frequencies()
    f5 = freqs[4]
    assert 570.0 < f5 < 575.0
    # the line inverted by hand: 800 - 3 p w / (2 pi (1 - s)) = f5
    w_star = (f_pwm - f5) * 2 * math.pi * (1 - slip) / (3 * p)
    f1_star = (f_pwm - f5) / 3
    assert f1_star == pytest.approx(76.0, abs=0.5)
    assert w_star == pytest.approx(154.0, abs=0.5)

    def line(w):
        return f_pwm - 3 * p * w / (2 * math.pi * (1 - slip))

    speeds = np.linspace(0.0, 260.0, 53)
    res = campbell(freqs, {"f_PWM - 3 f1": line}, speeds)
    (c,) = [c for c in res.crossings() if c["mode"] == 5]
    assert c["rotor_speed_rad_s"] == pytest.approx(w_star, rel=1e-9)
    assert c["frequency_hz"] == pytest.approx(f5, rel=1e-9)

    # the same through the library's families and derived columns
    res2 = campbell(freqs, harmonic_excitations(f_pwm, f1_of_rotor_speed(p, slip), m_max=2,
                                                k_max=3), speeds)
    res2 = res2.with_columns(f1_hz=f1_of_rotor_speed(p, slip),
                             speed_kmh=train_speed_kmh(r_wheel, ratio))
    (c2,) = [c for c in res2.crossings(f_max=3000.0)
             if c["mode"] == 5 and c["family"] == "f_PWM - 3 f1"]
    assert c2["rotor_speed_rad_s"] == pytest.approx(w_star, rel=1e-9)
    assert c2["f1_hz"] == pytest.approx(f1_star, rel=1e-9)
    assert c2["speed_kmh"] == pytest.approx(3.6 * r_wheel * w_star / ratio, rel=1e-9)
    assert all(c["frequency_hz"] <= 3000.0 for c in res2.crossings())
    # every family line of res2 is |m f_PWM + 3k f1| at every grid speed
    f1 = p * speeds / (2 * math.pi * (1 - slip))
    assert res2.excitation_hz["2 f_PWM - 6 f1"] == pytest.approx(np.abs(1600 - 6 * f1))
    table = res2.table()
    assert list(table.columns[:3]) == ["rotor_speed_rad_s", "f1_hz", "speed_kmh"]
    assert table["mode_5_hz"].to_numpy() == pytest.approx(np.full(len(speeds), f5))
    assert table["f1_hz"].to_numpy() == pytest.approx(f1)
    assert "f_PWM" not in res2.excitation_hz and "f_PWM - 6 f1" not in res2.excitation_hz


def test_helpers():
    f1 = f1_of_rotor_speed(3, 0.03)
    assert f1(154.0) == pytest.approx(3 * 154.0 / (2 * math.pi * 0.97))
    assert train_speed_kmh(0.625, 3.9)(154.0) == pytest.approx(154.0 / 3.9 * 0.625 * 3.6)
    with pytest.raises(ValueError, match="pole_pairs"):
        f1_of_rotor_speed(0)
    with pytest.raises(ValueError, match="slip"):
        f1_of_rotor_speed(3, 1.0)
    with pytest.raises(ValueError, match="wheel_radius"):
        train_speed_kmh(-0.6, 3.9)
    with pytest.raises(ValueError, match="gear_ratio"):
        train_speed_kmh(0.6, 0.0)
    with pytest.raises(ValueError, match="f_pwm"):
        harmonic_excitations(-800.0, f1)


def test_bad_arguments_are_refused():
    exc = {"w": linear(1.0)}
    with pytest.raises(ValueError, match="strictly increasing"):
        campbell(MODES, exc, [0.0, 2.0, 1.0])
    with pytest.raises(ValueError, match=">= 0 rad/s"):
        campbell(MODES, exc, [-1.0, 2.0])
    with pytest.raises(ValueError, match="at least 2"):
        campbell(MODES, exc, [1.0])
    with pytest.raises(TypeError, match="excitation 'bad'"):
        campbell(MODES, {"bad": 3.0}, [0.0, 1.0])
    with pytest.raises(ValueError, match="excitations is empty"):
        campbell(MODES, {}, [0.0, 1.0])
    with pytest.raises(ValueError, match="gave 3 modes"):
        campbell(lambda w: np.zeros(2 if w < 1 else 3), exc, [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="mode_frequencies"):
        campbell([[1.0, 2.0]], exc, [0.0, 1.0])
    res = campbell(MODES, exc, [0.0, 1000.0])
    with pytest.raises(ValueError, match="mode 9"):
        res.crossings(modes=[9])
    with pytest.raises(KeyError, match="no excitation 'x'"):
        res.crossings(families=["x"])
    with pytest.raises(TypeError, match="derived column 'v'"):
        res.with_columns(v=1.0)


def test_plot_is_written_atomically_with_the_legend_below_the_axes(tmp_path):
    freqs, _ = fully_suspended_drive().natural_frequencies()
    f1 = f1_of_rotor_speed(3, 0.03)
    res = campbell(freqs, harmonic_excitations(800.0, f1, m_max=3, k_max=3),
                   np.linspace(0.0, 300.0, 151))
    cr = res.crossings()
    path = tmp_path / "campbell.png"
    fig = plot_campbell(res, path, crossings=cr, labels=[f"c{i}" for i in range(len(cr))])
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["campbell.png"]      # no temporary left
    ax = fig.axes[0]
    assert ax.get_xlabel() == "rotor speed [rad/s]"
    assert ax.get_ylabel() == "frequency [Hz]"
    fig.canvas.draw()
    legend_box = ax.get_legend().get_window_extent()
    assert legend_box.y1 < ax.get_window_extent().y0          # below the data, not on it
    texts = {t.get_text() for t in ax.texts}
    assert {f"c{i}" for i in range(len(cr))} <= texts
    assert "mode 5" in texts
    with pytest.raises(ValueError, match="labels"):
        plot_campbell(res, None, crossings=cr, labels=["one"])
