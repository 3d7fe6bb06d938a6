"""Torsion chains: inertias joined by shafts, couplings and gear meshes.

A ``TorsionChain`` is the data of a drive line (the seed papers' basic
calculation model): it gives the mass, stiffness and damping matrices in
physical coordinates, the undamped natural frequencies and mode shapes
(MATLAB's ``eig(k, J)``), and the same chain as a co-simulation topology of
one FMU per component.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg

from ..master import Topology
from .modes import damped_modes, incidence, undamped_modes
from .signals import fit_damped_sine


@dataclass
class Coupling:
    """A compliant element between inertia k and k+1. ``ratio`` != 1 makes it
    a gear mesh (w_k = ratio * w_(k+1)); ``c`` and ``d`` are then referred to
    the first inertia (the pinion)."""

    c: float
    d: float = 0.0
    ratio: float = 1.0
    name: str = ""

    @property
    def is_gear(self) -> bool:
        return self.ratio != 1.0


@dataclass
class TorsionChain:
    inertias: list[float]
    couplings: list[Coupling]
    names: list[str] = field(default_factory=list)

    def __post_init__(self):
        if len(self.couplings) != len(self.inertias) - 1:
            raise ValueError(f"a chain of {len(self.inertias)} inertias needs "
                             f"{len(self.inertias) - 1} couplings, not {len(self.couplings)}")
        if not self.names:
            self.names = [f"m{k + 1}" for k in range(len(self.inertias))]
        for k, c in enumerate(self.couplings):
            if not c.name:
                c.name = f"{'g' if c.is_gear else 's'}{k + 1}"

    @property
    def n(self) -> int:
        return len(self.inertias)

    def matrices(self):
        """(M, K, C): J q'' + C q' + K q = 0 with q the absolute angles."""
        n = self.n
        M = np.diag(self.inertias).astype(float)
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        for k, cp in enumerate(self.couplings):
            b = np.zeros(n)
            b[k], b[k + 1] = -1.0, cp.ratio          # deflection = ratio*q_(k+1) - q_k
            K += cp.c * np.outer(b, b)
            C += cp.d * np.outer(b, b)
        return M, K, C

    @property
    def coupling_names(self) -> list[str]:
        return [c.name for c in self.couplings]

    def modes(self):
        """Undamped modes with energy shares (``tracdyn.analysis.modes``)."""
        M, K, _ = self.matrices()
        return undamped_modes(M, K, self.names, [c.c for c in self.couplings],
                              incidence(self.n, [c.ratio for c in self.couplings]),
                              self.coupling_names)

    def damped_modes(self, C_extra=None, **kw):
        """Damped modes of the chain, with an optional extra damping matrix
        (e.g. the wheel-rail contact's C1 r^2/v at the wheels)."""
        M, K, C = self.matrices()
        if C_extra is not None:
            C = C + C_extra
        return damped_modes(M, C, K, self.names, [c.c for c in self.couplings],
                            incidence(self.n, [c.ratio for c in self.couplings]),
                            self.coupling_names, **kw)

    def natural_frequencies(self):
        """Undamped natural frequencies (Hz, ascending) and mass-normalised
        mode shapes (columns)."""
        M, K, _ = self.matrices()
        w2, V = scipy.linalg.eigh(K, M)
        return np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi), V

    def topology(self, fmu_dir="fmus", step_size=1e-4, algorithm="auto", w0=None,
                 phi0=None, inertia_fmus=None, **topology_options):
        """One Inertia FMU per inertia and one SpringDamper or GearMesh FMU per
        coupling; free ends; optional initial angles and speeds.

        ``fmu_dir`` is the folder of the FMUs (``<name>.fmu``) or a mapping
        FMU name -> path (as a sweep's workers get them); ``inertia_fmus``
        maps inertia names to another FMU with the same flanges (for example
        ``{"wheel_a": "Wheel"}``, whose extra ``rail`` flange is left to the
        caller to connect)."""
        if isinstance(fmu_dir, Mapping):
            paths = {name: Path(p) for name, p in fmu_dir.items()}
            fmu = paths.__getitem__
        else:
            def fmu(name, folder=Path(fmu_dir)):
                return folder / f"{name}.fmu"
        inertia_fmus = inertia_fmus or {}
        topo = Topology(step_size=step_size, algorithm=algorithm, **topology_options)
        masses = []
        for k, (name, J) in enumerate(zip(self.names, self.inertias)):
            values = {"J": J}
            if w0 is not None:
                values["w"] = float(w0[k])
            if phi0 is not None:
                values["phi"] = float(phi0[k])
            masses.append(topo.add(name, fmu(inertia_fmus.get(name, "Inertia")), **values))
        for k, cp in enumerate(self.couplings):
            if cp.is_gear:
                el = topo.add(cp.name, fmu("GearMesh"), c=cp.c, d=cp.d, ratio=cp.ratio)
            else:
                el = topo.add(cp.name, fmu("SpringDamper"), c=cp.c, d=cp.d)
            topo.connect(masses[k].flange_b, el.flange_a)
            topo.connect(el.flange_b, masses[k + 1].flange_a)
        topo.free(masses[0].flange_a)
        topo.free(masses[-1].flange_b)
        return topo

    def modal_speeds(self, speeds: np.ndarray) -> np.ndarray:
        """Modal coordinates of a speed history (rows: time, columns: the
        inertias' angular velocities): eta = V^T M w, one column per mode."""
        M, _, _ = self.matrices()
        _, V = self.natural_frequencies()
        return np.asarray(speeds) @ (M @ V)

    def frequencies_from_response(self, t, speeds, modes=None) -> np.ndarray:
        """Natural frequencies (Hz) identified from a free response: each modal
        coordinate is fitted with a damped sine (mode 0, the rigid-body
        rotation, is skipped and reported as 0)."""
        eta = self.modal_speeds(speeds)
        modes = range(1, self.n) if modes is None else modes
        out = np.zeros(self.n)
        for k in modes:
            out[k] = fit_damped_sine(t, eta[:, k]).frequency
        return out
