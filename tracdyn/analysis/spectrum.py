"""Amplitude spectra of sampled signals, their spectral lines, and the
harmonic families of the air-gap torque of a PWM-fed induction machine.

* ``amplitude_spectrum(t, y)``: one-sided amplitude spectrum, scaled so that
  a sine of amplitude A reads A at its bin (the window's coherent gain is
  corrected); frequencies in Hz, amplitudes in the unit of ``y``.
* ``spectral_lines(t, y)``: the peaks of that spectrum above a threshold,
  each with its frequency interpolated between the bins, its amplitude
  corrected for the scalloping loss of the window, and its amplitude in % of
  the mean of ``y`` -- the form of the table of torque harmonics (Table 3,
  "magnitude in % of the mean torque") in V. Dybala, "The electromagnetically
  excited resonance of the pinion in fully-suspended drive of a locomotive
  and its sensitivity on the torsion stiffness of the rotor shaft", CTU
  Prague (2021).
* ``torque_harmonic_families(f_pwm, f1, m_max, k_max)``: the frequencies
  at which a carrier-based PWM inverter puts torque harmonics,
  m f_PWM + 3k f1 with m + k even (derivation in its docstring), and the
  low-order lines 6k f1.
* ``classify_lines(lines, families, tol_hz)``: each measured line labelled
  with the nearest family line within a tolerance.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

__all__ = ["Spectrum", "amplitude_spectrum", "spectral_lines", "torque_harmonic_families",
           "classify_lines", "check_uniform"]


@dataclass
class Spectrum:
    """A one-sided amplitude spectrum.

    ``freq_hz[i]`` = i / (N dt) [Hz]; ``amplitude[i]`` in the unit of the
    signal: a sine of amplitude A whose frequency falls on bin i reads A there
    (between bins it reads less, by the window's scalloping loss, which
    ``spectral_lines`` corrects). ``amplitude[0]`` is the mean of the signal
    if it was kept, 0 if it was removed. ``mean`` is the mean of the signal
    in either case, ``bin_hz`` the bin spacing 1 / (N dt) [Hz], ``dt`` the
    sampling step [s], ``window`` the window samples used (length N)."""

    freq_hz: np.ndarray
    amplitude: np.ndarray
    mean: float
    bin_hz: float
    dt: float
    window: np.ndarray
    mean_removed: bool


def check_uniform(t, rtol: float = 1e-6) -> float:
    """The sampling step [s] of a uniformly sampled, increasing time vector
    ``t`` [s]; a ValueError naming the largest deviation of a step from the
    uniform step (t[-1] - t[0]) / (N - 1) if it exceeds ``rtol`` times that
    step (the default 1e-6 accepts the rounding of accumulated fixed steps)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError(f"t must be a 1-D time vector of at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t contains non-finite values")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise ValueError(f"t must be strictly increasing: t[{i}] = {t[i]!r} s, "
                         f"t[{i + 1}] = {t[i + 1]!r} s")
    dt = (t[-1] - t[0]) / (len(t) - 1)
    dev = np.abs(steps - dt)
    i = int(np.argmax(dev))
    if dev[i] > rtol * dt:
        raise ValueError(
            f"t is not uniformly sampled: the step t[{i + 1}] - t[{i}] = {steps[i]:.6g} s deviates "
            f"by {dev[i]:.3g} s ({dev[i] / dt:.3g} of the mean step {dt:.6g} s; tolerance "
            f"rtol = {rtol:g}); resample onto a uniform grid first (e.g. numpy.interp)")
    return float(dt)


def _window(window, n: int) -> np.ndarray:
    if window is None:
        window = "boxcar"
    if isinstance(window, (np.ndarray, list)):
        w = np.asarray(window, dtype=float)
        if w.shape != (n,):
            raise ValueError(f"window array must have the length of y ({n}), got shape {w.shape}")
    else:
        try:
            w = scipy.signal.get_window(window, n, fftbins=True)   # periodic (DFT-even) form
        except (ValueError, TypeError) as exc:
            raise ValueError(f"unknown window {window!r}: {exc}") from None
    if not np.all(np.isfinite(w)) or w.sum() <= 0:
        raise ValueError(f"window {window!r} must be finite with a positive sum")
    return w


def _signal(t, y, uniform_rtol):
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or t.shape != y.shape:
        raise ValueError(f"t and y must be 1-D of the same length, got shapes {t.shape} "
                         f"and {y.shape}")
    if len(y) < 8:
        raise ValueError(f"need at least 8 samples for a spectrum, got {len(y)}")
    if not np.all(np.isfinite(y)):
        raise ValueError("y contains non-finite values")
    return t, y, check_uniform(t, uniform_rtol)


def amplitude_spectrum(t, y, window="hann", remove_mean: bool = True,
                       uniform_rtol: float = 1e-6) -> Spectrum:
    """One-sided amplitude spectrum of the uniformly sampled signal y(t).

    t : time [s], uniformly sampled (refused otherwise, see ``check_uniform``)
    y : the signal, any unit (e.g. N m); the amplitudes come in that unit
    window : a ``scipy.signal.get_window`` name or tuple ("hann", "flattop",
        ("kaiser", 8), "boxcar"; None = "boxcar") in its periodic form, or
        an array of length N
    remove_mean : subtract the mean before windowing (default). Kept, the
        mean reads at bin 0, and its window leakage shows in the first bins
        (for "hann", half the mean at bin 1).

    Scaling: A_i = 2 |X_i| / sum(w) for 0 < i < N/2 and |X_i| / sum(w) at
    bin 0 and (N even) at the Nyquist bin, X = FFT(w y): a sine
    A cos(2 pi f_i t + phi) on bin i reads A, a constant c reads c at bin 0.
    """
    t, y, dt = _signal(t, y, uniform_rtol)
    n = len(y)
    w = _window(window, n)
    mean = float(np.mean(y))
    x = y - mean if remove_mean else y
    X = np.fft.rfft(x * w)
    amp = np.abs(X) / w.sum()
    amp[1:] *= 2.0
    if n % 2 == 0:
        amp[-1] /= 2.0                     # the Nyquist bin has no mirror image
    freq = np.fft.rfftfreq(n, dt)
    return Spectrum(freq, amp, mean, 1.0 / (n * dt), dt, w, bool(remove_mean))


def _kernel(w: np.ndarray, pad: int = 128, span: float = 3.0):
    """|W(x)| / W(0) of the window at offsets x = 0 .. span bins, on a grid of
    1/pad bin (zero-padded FFT). Windows longer than 16384 samples are
    resampled to 16384 (the kernel near the main lobe converges as 1/N^2)."""
    m = len(w)
    if m > 16384:
        w = np.interp(np.linspace(0, m - 1, 16384), np.arange(m), w)
        m = 16384
    W = np.abs(np.fft.rfft(w, pad * m))
    n_pts = int(span * pad) + 1
    x = np.arange(n_pts) / pad
    return x, W[:n_pts] / W[0]


def spectral_lines(t, y, min_relative: float = 0.01, window="hann", reference=None,
                   f_min: float = 0.0, f_max: float | None = None,
                   min_separation_hz: float | None = None, max_lines: int | None = None,
                   uniform_rtol: float = 1e-6) -> list[dict]:
    """The spectral lines (peaks) of y(t) above a threshold, mean removed.

    min_relative : a peak counts if its (corrected) amplitude is at least
        ``min_relative`` times the reference amplitude (default 0.01 = 1 %)
    reference : the reference amplitude in the unit of y (e.g. the nominal
        torque [N m]); default |mean(y)|. A zero-mean signal needs one.
    f_min, f_max : the frequency band searched [Hz] (default: bin 1 up to
        the Nyquist frequency)
    min_separation_hz : the smallest distance of two reported peaks [Hz]
        (default: 2 bins); of closer ones the larger is kept
    max_lines : keep only the largest ones

    Each peak at bin k (a local maximum of the amplitude spectrum) is
    refined with its larger neighbour: the offset d (0..0.5 bin) of the line
    from bin k is the one at which the window's kernel gives the measured
    ratio of the two bins, |W(1 - d)| / |W(d)| = A_(k+-1) / A_k (the kernel
    of the window actually used, from a zero-padded FFT; for Hann it is
    d = (2 r - 1) / (1 + r)), and the amplitude A_k / |W(d)| corrects the
    scalloping loss. Exact for a single sine far from other lines.

    Returns a list sorted by frequency of dicts ``{freq_hz, amplitude,
    percent_of_mean, percent_of_reference, bin}``: amplitude in the unit of
    y, percent_of_mean = 100 amplitude / |mean(y)| (nan for a zero mean),
    percent_of_reference = 100 amplitude / reference.
    """
    if not (np.isfinite(min_relative) and min_relative >= 0):
        raise ValueError(f"min_relative must be >= 0, got {min_relative!r}")
    spec = amplitude_spectrum(t, y, window=window, remove_mean=True, uniform_rtol=uniform_rtol)
    mean_abs = abs(spec.mean)
    if mean_abs <= 1e-9 * float(np.max(np.abs(y))):      # zero up to rounding
        mean_abs = 0.0
    if reference is None:
        if mean_abs == 0:
            raise ValueError("y has zero mean: give a reference amplitude (reference=...) for "
                             "the threshold min_relative")
        reference = mean_abs
    if not (np.isfinite(reference) and reference > 0):
        raise ValueError(f"reference must be a positive amplitude, got {reference!r}")
    f_hi = spec.freq_hz[-1] if f_max is None else float(f_max)
    if not (0 <= f_min < f_hi):
        raise ValueError(f"need 0 <= f_min < f_max, got f_min = {f_min!r}, f_max = {f_max!r}")
    sep_bins = 2.0 if min_separation_hz is None else float(min_separation_hz) / spec.bin_hz
    if not sep_bins > 0:
        raise ValueError(f"min_separation_hz must be > 0, got {min_separation_hz!r}")
    A = spec.amplitude
    x, K = _kernel(spec.window)
    # ratio r(d) = |W(1 - d)| / |W(d)| for d in [0, 0.5]
    d_grid = x[x <= 0.5 + 1e-12]
    ratio = np.interp(1.0 - d_grid, x, K) / np.interp(d_grid, x, K)
    monotonic = bool(np.all(np.diff(ratio) > 0))
    threshold = min_relative * reference
    # candidate peaks: local maxima (bins 1 .. N/2 - 1) whose bin value could
    # reach the threshold after the largest scalloping correction
    worst = np.interp(0.5, x, K)
    peaks, _ = scipy.signal.find_peaks(A, height=threshold * worst * (1 - 1e-9),
                                       distance=max(1, int(np.floor(sep_bins))))
    lines = []
    for k in peaks:
        if k < 1 or k >= len(A) - 1:
            continue
        left, right = A[k - 1], A[k + 1]
        s = 1 if right >= left else -1
        r = (right if s > 0 else left) / A[k]
        if monotonic:
            d = float(np.interp(r, ratio, d_grid))
        else:                              # Gaussian (log-parabolic) interpolation
            a, b, c = np.log(np.array([left, A[k], right]) + 1e-300)
            d = abs(0.5 * (a - c) / (a - 2 * b + c))
        gain = float(np.interp(d, x, K))
        amp = float(A[k] / gain)
        f = float((k + s * d) * spec.bin_hz)
        if amp < threshold or f < f_min or f > f_hi:
            continue
        lines.append({"freq_hz": f, "amplitude": amp,
                      "percent_of_mean": 100.0 * amp / mean_abs if mean_abs > 0 else float("nan"),
                      "percent_of_reference": 100.0 * amp / reference, "bin": int(k)})
    if max_lines is not None:
        lines = sorted(lines, key=lambda L: -L["amplitude"])[:int(max_lines)]
    return sorted(lines, key=lambda L: L["freq_hz"])


# ---------------------------------------------------------------- PWM families
def _coefficient(c: int, symbol: str) -> str:
    return symbol if c == 1 else f"{c} {symbol}"


def family_label(m: int, k: int) -> str:
    """The label of the line m f_PWM + 3k f1: "f_PWM - 3 f1", "2 f_PWM + 6 f1",
    "2 f_PWM", "6 f1"."""
    if m == 0:
        return _coefficient(3 * k, "f1")
    head = _coefficient(m, "f_PWM")
    if k == 0:
        return head
    return f"{head} {'+' if k > 0 else '-'} {_coefficient(3 * abs(k), 'f1')}"


def _n_low(low_order, k_max: int) -> int:
    if low_order is True:
        return max(1, k_max // 2)
    if low_order is False or low_order is None:
        return 0
    if int(low_order) != low_order or low_order < 0:
        raise ValueError(f"low_order must be True, False or an integer >= 0, got {low_order!r}")
    return int(low_order)


def family_indices(m_max: int, k_max: int, low_order: bool | int = True) -> list[tuple[int, int]]:
    """The (m, k) of the torque families m f_PWM + 3k f1 with m + k even:
    m = 1 .. m_max, k = -k_max .. k_max, and the low-order lines m = 0,
    k = 2 j (6 f1, 12 f1, ..) for j = 1 .. n_low: ``low_order`` True gives
    n_low = max(1, k_max // 2) (up to 3 k_max f1, at least 6 f1), an integer
    gives n_low itself, False none."""
    for name, v in (("m_max", m_max), ("k_max", k_max)):
        if int(v) != v or v < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
    m_max, k_max = int(m_max), int(k_max)
    out = [(0, 2 * j) for j in range(1, _n_low(low_order, k_max) + 1)]
    for m in range(1, m_max + 1):
        out += [(m, k) for k in range(-k_max, k_max + 1) if (m + k) % 2 == 0]
    return out


def torque_harmonic_families(f_pwm: float, f1: float, m_max: int = 3, k_max: int = 3,
                             low_order: bool | int = True,
                             f_max: float | None = None) -> list[dict]:
    """Frequencies [Hz] of the torque harmonics of an induction machine fed by
    a carrier-based (asynchronous, sine-triangle or space-vector) PWM inverter.

    f_pwm : carrier (switching) frequency f_PWM [Hz]; f1 : fundamental
    (stator) frequency [Hz]; m_max : the highest carrier multiple m;
    k_max : the highest |k| in m f_PWM + 3k f1; low_order : the lines
    6 f1, 12 f1, .. (m = 0): True for 6 j f1 up to 3 k_max f1 (at least
    6 f1), an integer n for 6 f1 .. 6 n f1, False for none; f_max : drop
    lines above [Hz].

    Why m f_PWM + 3k f1 with m + k even: the phase voltages of carrier PWM
    (Holmes and Lipo, Pulse Width Modulation for Power Converters, 2003,
    ch. 3) carry the sidebands m f_PWM + n f1 (n signed) with m + n odd. In
    phase b the term has the phase -n 2 pi / 3, so the three phases form a
    positive-sequence set if n = 1 (mod 3), a negative-sequence set if
    n = -1 (mod 3) and a zero-sequence set (no current in a star-connected
    machine) if n = 0 (mod 3). The harmonic current reacts with the
    fundamental flux, which turns at +f1: a positive-sequence set at
    m f_PWM + n f1 gives torque at m f_PWM + (n - 1) f1, a negative-sequence
    set at m f_PWM + (n + 1) f1. Both shifts make n -+ 1 = 3k a multiple of
    3, and since n = 3k +- 1 has the parity of k + 1, m + n odd is m + k
    even. So the first carrier group gives torque at f_PWM +- 3 f1,
    f_PWM +- 9 f1 (not at f_PWM itself), the second at 2 f_PWM,
    2 f_PWM +- 6 f1, the third at 3 f_PWM +- 3 f1, and the base band
    (m = 0, k even) at 6 f1, 12 f1: these need low-order voltage harmonics
    (6k +- 1) f1, which ideal asynchronous carrier PWM does not make but
    dead time, overmodulation and synchronous PWM do. A line
    m f_PWM + 3k f1 < 0 (low f_PWM / f1) appears at its absolute value;
    lines at 0 Hz are dropped.

    Returns dicts ``{freq_hz, family, m, k, n_f1}`` (n_f1 = 3k, the signed
    multiple of f1) ordered by m, then k: e.g. at f_PWM = 800 Hz, f1 = 76 Hz
    ``{"freq_hz": 572.0, "family": "f_PWM - 3 f1", "m": 1, "k": -1, ...}``.
    """
    if not (np.isfinite(f_pwm) and f_pwm > 0):
        raise ValueError(f"f_pwm must be a positive frequency [Hz], got {f_pwm!r}")
    if not (np.isfinite(f1) and f1 >= 0):
        raise ValueError(f"f1 must be a frequency >= 0 [Hz], got {f1!r}")
    if f_max is not None and not f_max > 0:
        raise ValueError(f"f_max must be > 0 [Hz], got {f_max!r}")
    out = []
    for m, k in family_indices(m_max, k_max, low_order):
        f = abs(m * f_pwm + 3 * k * f1)
        if f == 0 or (f_max is not None and f > f_max):
            continue
        out.append({"freq_hz": float(f), "family": family_label(m, k), "m": m, "k": k,
                    "n_f1": 3 * k})
    return out


def classify_lines(lines, families, tol_hz: float) -> list[dict]:
    """Label each measured line with the family line nearest to it within
    ``tol_hz`` [Hz] (else family None).

    lines : dicts with ``freq_hz`` (as from ``spectral_lines``) or
        frequencies [Hz]; families : dicts with ``freq_hz`` and ``family``
        (as from ``torque_harmonic_families``).
    Returns copies of the lines (a frequency becomes ``{"freq_hz": f}``) with
    ``family`` (label or None), ``m``, ``k``, ``family_freq_hz`` and
    ``deviation_hz`` (measured - family line; None when unclassified).
    """
    if not (np.isfinite(tol_hz) and tol_hz > 0):
        raise ValueError(f"tol_hz must be a positive tolerance [Hz], got {tol_hz!r}")
    fam = list(families)
    for i, F in enumerate(fam):
        if "freq_hz" not in F or "family" not in F:
            raise ValueError(f"families[{i}] needs the keys freq_hz and family, got {sorted(F)}")
    fam_f = np.array([F["freq_hz"] for F in fam], dtype=float)
    out = []
    for i, line in enumerate(lines):
        row = dict(line) if isinstance(line, dict) else {"freq_hz": float(line)}
        if "freq_hz" not in row:
            raise ValueError(f"lines[{i}] has no freq_hz: {line!r}")
        f = float(row["freq_hz"])
        row.update(family=None, m=None, k=None, family_freq_hz=None, deviation_hz=None)
        if len(fam_f):
            j = int(np.argmin(np.abs(fam_f - f)))
            if abs(fam_f[j] - f) <= tol_hz:
                row.update(family=fam[j]["family"], m=fam[j].get("m"), k=fam[j].get("k"),
                           family_freq_hz=float(fam_f[j]), deviation_hz=f - float(fam_f[j]))
        out.append(row)
    return out
