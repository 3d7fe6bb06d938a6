"""Campbell diagrams: natural frequencies and excitation lines against the
rotor speed, and their crossings (the potential resonance areas).

``campbell(mode_frequencies, excitations, speeds)`` tabulates the natural
frequencies [Hz] (fixed, or a function of the rotor speed) and the
excitation frequencies [Hz] (functions of the rotor speed w [rad/s]) on a
speed grid; ``CampbellResult.crossings()`` finds every speed at which an
excitation line meets a mode, by sign change on the grid refined by
``scipy.optimize.brentq`` on the functions themselves, so a crossing is as
exact as the functions are, not as the grid. ``plot_campbell`` draws the
diagram (as Fig. 18 of V. Dybala, "The electromagnetically excited
resonance of the pinion in fully-suspended drive of a locomotive and its
sensitivity on the torsion stiffness of the rotor shaft", CTU Prague, 2021,
whose resonance area III is mode 5, 572 Hz, met by f_PWM - 3 f1 with
f_PWM = 800 Hz and f1 = 76 Hz at a rotor speed of 154 rad/s).

Helpers for traction drives: ``f1_of_rotor_speed(pole_pairs, slip)`` (the
stator frequency f1 = p w / (2 pi (1 - s)) [Hz]), ``train_speed_kmh(
wheel_radius, gear_ratio)`` and ``harmonic_excitations(f_pwm, f1_of_speed)``
(the PWM torque families of ``tracdyn.analysis.spectrum`` as lines).
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq

from ..io import atomic_write_with
from .spectrum import family_indices, family_label

__all__ = ["CampbellResult", "campbell", "plot_campbell", "f1_of_rotor_speed",
           "train_speed_kmh", "harmonic_excitations"]


def f1_of_rotor_speed(pole_pairs: int, slip: float = 0.0) -> Callable:
    """f1(w) = p w / (2 pi (1 - slip)) [Hz]: the stator frequency of an
    induction machine with ``pole_pairs`` p whose rotor turns at w [rad/s]
    with the (motoring) ``slip`` s = 1 - p w / (2 pi f1) (0 <= s < 1)."""
    if int(pole_pairs) != pole_pairs or pole_pairs < 1:
        raise ValueError(f"pole_pairs must be an integer >= 1, got {pole_pairs!r}")
    if not (np.isfinite(slip) and 0 <= slip < 1):
        raise ValueError(f"slip must be in [0, 1), got {slip!r}")
    p, s = int(pole_pairs), float(slip)

    def f1(w):
        return p * np.asarray(w, dtype=float) / (2 * np.pi * (1 - s))
    f1.__doc__ = f"f1 [Hz] of rotor speed w [rad/s]: p = {p}, slip = {s}"
    return f1


def train_speed_kmh(wheel_radius: float, gear_ratio: float) -> Callable:
    """v(w) = 3.6 r w / i [km/h]: the train speed at rotor speed w [rad/s]
    for a wheel radius r [m] and a gear ratio i (rotor speed / wheel speed),
    without creep."""
    for name, v in (("wheel_radius", wheel_radius), ("gear_ratio", gear_ratio)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be > 0, got {v!r}")
    r, i = float(wheel_radius), float(gear_ratio)

    def v(w):
        return 3.6 * r * np.asarray(w, dtype=float) / i
    v.__doc__ = f"train speed [km/h] of rotor speed w [rad/s]: r = {r} m, i = {i}"
    return v


def harmonic_excitations(f_pwm: float, f1_of_speed: Callable, m_max: int = 3, k_max: int = 3,
                         low_order: bool | int = True) -> dict[str, Callable]:
    """The torque harmonic families |m f_PWM + 3k f1(w)| with m + k even
    (``tracdyn.analysis.spectrum.torque_harmonic_families``, which explains
    the rule) as excitation lines {label: w [rad/s] -> frequency [Hz]} for
    ``campbell``; ``f_pwm`` [Hz] is constant, ``f1_of_speed`` gives f1 [Hz]
    at the rotor speed (e.g. ``f1_of_rotor_speed(3, 0.03)``)."""
    if not (np.isfinite(f_pwm) and f_pwm > 0):
        raise ValueError(f"f_pwm must be a positive frequency [Hz], got {f_pwm!r}")
    if not callable(f1_of_speed):
        raise TypeError(f"f1_of_speed must be a function of the rotor speed, got {f1_of_speed!r}")

    def line(m, k):
        def f(w):
            return np.abs(m * f_pwm + 3 * k * np.asarray(f1_of_speed(w), dtype=float))
        f.__doc__ = f"{family_label(m, k)} [Hz] of rotor speed [rad/s]"
        return f
    return {family_label(m, k): line(m, k) for m, k in family_indices(m_max, k_max, low_order)}


@dataclass
class CampbellResult:
    """The Campbell table on a rotor-speed grid.

    speeds : rotor speeds [rad/s] (ascending); mode_hz : natural frequencies
    [Hz], shape (len(speeds), n_modes), mode j + 1 in column j (mode 1: the
    rigid-body 0 Hz of a free drive, as in the papers' tables);
    excitation_hz : {label: frequencies [Hz] on the grid}; the functions they
    came from (for the root finding); derived : {column: function of the
    rotor speed} added by ``with_columns`` (e.g. f1_hz, speed_kmh)."""

    speeds: np.ndarray
    mode_hz: np.ndarray
    excitation_hz: dict[str, np.ndarray]
    mode_function: Callable
    excitation_functions: dict[str, Callable]
    derived: dict[str, Callable] = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        return self.mode_hz.shape[1]

    def with_columns(self, **functions) -> "CampbellResult":
        """A copy with derived columns, each a function of the rotor speed
        [rad/s], e.g. ``with_columns(f1_hz=f1_of_rotor_speed(3, 0.03),
        speed_kmh=train_speed_kmh(0.625, 3.9))``; they appear in ``table()``
        and in every crossing."""
        for name, f in functions.items():
            if not callable(f):
                raise TypeError(f"derived column {name!r} must be a function of the rotor "
                                f"speed, got {f!r}")
        return replace(self, derived={**self.derived, **functions})

    def table(self):
        """The grid as a pandas DataFrame: rotor_speed_rad_s, the derived
        columns, mode_1_hz .. mode_n_hz, and one column per excitation."""
        import pandas as pd
        cols = {"rotor_speed_rad_s": self.speeds}
        cols.update({name: np.array([float(f(x)) for x in self.speeds])
                     for name, f in self.derived.items()})
        cols.update({f"mode_{j + 1}_hz": self.mode_hz[:, j] for j in range(self.n_modes)})
        cols.update({label: v for label, v in self.excitation_hz.items()})
        return pd.DataFrame(cols)

    def _gap(self, j: int, label: str) -> Callable:
        fm, fe = self.mode_function, self.excitation_functions[label]
        return lambda w: float(fe(w)) - float(np.asarray(fm(w), dtype=float)[j])

    def crossings(self, f_max: float = 3000.0, f_min: float = 1.0, modes=None,
                  families=None) -> list[dict]:
        """Every crossing of an excitation line with a mode at a frequency
        f_min < f <= f_max [Hz] within the speed grid.

        A crossing is a sign change (or a zero) of excitation - mode between
        two grid speeds, refined with ``brentq`` on the functions to a
        relative 1e-14 in speed. The default f_min = 1 Hz leaves out the
        rigid-body mode at 0 Hz (which an eigensolver returns as some
        1e-5 Hz) and lines starting at 0 Hz at standstill: no resonance. A line that only touches a mode between two
        grid points (no sign change) is missed: use a grid fine enough for
        the curvature of the lines. ``modes`` (1-based) and ``families``
        (labels) restrict the search.

        Returns dicts ``{mode, family, rotor_speed_rad_s, frequency_hz,
        <derived columns>}`` sorted by rotor speed, then frequency."""
        if not (np.isfinite(f_max) and f_max > f_min):
            raise ValueError(f"need f_max > f_min, got f_max = {f_max!r}, f_min = {f_min!r}")
        js = range(self.n_modes) if modes is None else [int(m) - 1 for m in modes]
        for j in js:
            if not 0 <= j < self.n_modes:
                raise ValueError(f"mode {j + 1} is not among modes 1..{self.n_modes}")
        labels = list(self.excitation_hz) if families is None else list(families)
        for label in labels:
            if label not in self.excitation_hz:
                raise KeyError(f"no excitation {label!r}; known: {sorted(self.excitation_hz)}")
        w = self.speeds
        out = []
        for label in labels:
            fe = self.excitation_hz[label]
            for j in js:
                g = fe - self.mode_hz[:, j]
                gap = self._gap(j, label)
                roots = []
                for i in range(len(w) - 1):
                    if g[i] == 0:
                        roots.append(float(w[i]))
                    elif g[i] * g[i + 1] < 0:
                        roots.append(brentq(gap, w[i], w[i + 1], xtol=1e-300, rtol=1e-14,
                                            maxiter=200))
                if g[-1] == 0:
                    roots.append(float(w[-1]))
                for r in roots:
                    f = float(self.excitation_functions[label](r))
                    if not (f_min < f <= f_max):
                        continue
                    row = {"mode": j + 1, "family": label, "rotor_speed_rad_s": float(r),
                           "frequency_hz": f}
                    row.update({name: float(fn(r)) for name, fn in self.derived.items()})
                    out.append(row)
        out.sort(key=lambda c: (c["rotor_speed_rad_s"], c["frequency_hz"]))
        return out


def _mode_function(mode_frequencies) -> Callable:
    if callable(mode_frequencies):
        return mode_frequencies
    fixed = np.asarray(mode_frequencies, dtype=float)
    if fixed.ndim != 1 or len(fixed) == 0:
        raise ValueError(f"mode_frequencies must be a 1-D array of natural frequencies [Hz] or a "
                         f"function of the rotor speed, got shape {fixed.shape}")
    return lambda w: fixed


def campbell(mode_frequencies, excitations: Mapping[str, Callable], speeds) -> CampbellResult:
    """Tabulate a Campbell diagram.

    mode_frequencies : the natural frequencies [Hz] (n_modes), fixed, or a
        function rotor speed [rad/s] -> array (n_modes) for speed-dependent
        modes (the same number and order at every speed)
    excitations : {label: function rotor speed [rad/s] -> frequency [Hz]},
        e.g. ``harmonic_excitations(800, f1_of_rotor_speed(3, 0.03))`` or
        ``{"3 f1": lambda w: 3 * f1(w)}`` (a line outside the PWM families, e.g.
        the 3 f1 torque line of the paper's Table 3)
    speeds : the rotor-speed grid [rad/s], strictly increasing, >= 0
    """
    w = np.asarray(speeds, dtype=float)
    if w.ndim != 1 or len(w) < 2:
        raise ValueError(f"speeds must be a 1-D grid of at least 2 rotor speeds [rad/s], got "
                         f"shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(np.diff(w) <= 0):
        raise ValueError("speeds must be finite and strictly increasing")
    if w[0] < 0:
        raise ValueError(f"speeds must be >= 0 rad/s, got {w[0]!r}")
    fm = _mode_function(mode_frequencies)
    modes = []
    for x in w:
        f = np.asarray(fm(float(x)), dtype=float).ravel()
        if modes and f.shape != modes[0].shape:
            raise ValueError(f"mode_frequencies({x!r}) gave {f.size} modes, at "
                             f"{w[0]!r} rad/s {modes[0].size}")
        if not np.all(np.isfinite(f)) or np.any(f < 0):
            raise ValueError(f"mode_frequencies at {x!r} rad/s must be finite and >= 0 Hz, got {f}")
        modes.append(f)
    if not excitations:
        raise ValueError("excitations is empty: give {label: function of the rotor speed}")
    exc, funcs = {}, {}
    for label, fn in excitations.items():
        if not callable(fn):
            raise TypeError(f"excitation {label!r} must be a function of the rotor speed, "
                            f"got {fn!r}")
        vals = np.array([float(fn(float(x))) for x in w])
        if not np.all(np.isfinite(vals)):
            raise ValueError(f"excitation {label!r} is not finite on the speed grid")
        exc[str(label)], funcs[str(label)] = vals, fn
    return CampbellResult(w, np.vstack(modes), exc, fm, funcs)


def plot_campbell(result: CampbellResult, path=None, f_max: float = 3000.0, crossings=None,
                  labels=None, title: str = "Campbell diagram", annotate: bool = True,
                  dpi: int = 120):
    """The Campbell diagram: the modes (grey, labelled "mode j" at the right
    edge), the excitation lines (coloured, in a legend below the axes), and
    the crossings marked (circles) and labelled.

    crossings : the crossings to mark (default ``result.crossings(f_max)``);
    labels : a label per crossing (e.g. "I".."V"), default its number;
    path : a PNG written atomically (``tracdyn.io.atomic_write_with``).
    Axes: "rotor speed [rad/s]" and "frequency [Hz]" up to f_max. Returns
    the figure."""
    import matplotlib
    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if crossings is None:
        crossings = result.crossings(f_max=f_max)
    if labels is None:
        labels = [str(i + 1) for i in range(len(crossings))]
    if len(labels) != len(crossings):
        raise ValueError(f"{len(labels)} labels for {len(crossings)} crossings")
    w = result.speeds
    fig, ax = plt.subplots(figsize=(9, 6.5))
    groups = []                            # modes whose right-edge labels would overlap
    for j in range(result.n_modes):
        f = result.mode_hz[:, j]
        if np.all(f > f_max):
            continue
        ax.plot(w, f, color="0.35", lw=1.4, zorder=2)
        if groups and f[-1] - result.mode_hz[-1, groups[-1][-1]] < 0.03 * f_max:
            groups[-1].append(j)
        else:
            groups.append([j])
    for g in groups:
        text = f"mode {g[0] + 1}" if len(g) == 1 else f"modes {g[0] + 1}-{g[-1] + 1}"
        y = float(np.mean(result.mode_hz[-1, g]))
        if y <= f_max:
            ax.annotate(text, (w[-1], y), xytext=(3, 0), textcoords="offset points",
                        va="center", fontsize="small", color="0.25", annotation_clip=False)
    cmap = plt.get_cmap("tab20")
    for i, (label, f) in enumerate(result.excitation_hz.items()):
        ax.plot(w, f, color=cmap(i % 20), lw=1.1, ls="--" if i >= 20 else "-", label=label,
                zorder=1)
    for c, lab in zip(crossings, labels):
        ax.plot(c["rotor_speed_rad_s"], c["frequency_hz"], "o", mfc="none", mec="k", ms=9,
                mew=1.5, zorder=3)
        if annotate:
            ax.annotate(lab, (c["rotor_speed_rad_s"], c["frequency_hz"]), xytext=(5, 6),
                        textcoords="offset points", fontsize="small", fontweight="bold",
                        zorder=4)
    ax.set_xlim(w[0], w[-1])
    ax.set_ylim(0, f_max)
    ax.set_xlabel("rotor speed [rad/s]")
    ax.set_ylabel("frequency [Hz]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    n = len(result.excitation_hz)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=min(5, max(1, n)),
              fontsize="small", frameon=False)
    fig.tight_layout()
    if path is not None:
        atomic_write_with(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi,
                                                        bbox_inches="tight"))
        plt.close(fig)
    return fig
