"""summary.json parts and CSV tables of the dc_drive_stability study, from
its region maps (``maps()``), the FMU checks and the model."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .model import (MODE_NAMES, REGIONS, Params, Readings, boundaries, exact_modes, region,
                    rigid_limit, undamped_modes)


def table_point(par: Params, rd: Readings, paper_data: dict) -> dict:
    """Frequencies, shapes, eigenvalues and regions at Table 1's k1/k2 and c2."""
    u0 = undamped_modes(par, with_kem=False)
    u1 = undamped_modes(par, with_kem=True, reading=rd.k_em)
    em_t = exact_modes(par)
    eb_table = boundaries(par, rd)
    paper = paper_data["fig5_frequencies_hz"]["printed_k2" if rd.k2 == "printed" else "geometric_k2"]
    return {
        "k1_over_k2": par.k1 / par.k2, "c2": par.c2,
        "frequencies_hz": {
            "paper_fig5_k_em_0": paper,
            "ours_undamped_k_em_0": [m.frequency for m in u0],
            "ours_undamped_k_em": [m.frequency for m in u1],
            "ours_exact_damped": [em_t.frequency(n) for n in MODE_NAMES],
            "difference_k_em_0": [m.frequency - f for m, f in zip(u0, paper)]},
        "k_em_N_m_per_rad": [m.k_em for m in u1],
        "mode_shapes_k_em_0": [m.shape.tolist() for m in u0],
        "mode_shapes_k_em": [m.shape.tolist() for m in u1],
        "exact_eigenvalues": {n: [[l.real, l.imag] for l in em_t.eigenvalues[n]] for n in MODE_NAMES},
        "exact_region": region(em_t.growth("low") > 0, em_t.growth("high") > 0),
        "energy_balance_boundaries": {"c_low": eb_table["low"], "c_high": eb_table["high"],
                                      "c_rigid_field_held": eb_table["rigid"]},
        "energy_balance_region": region(par.c2 < eb_table["low"], par.c2 < eb_table["high"]),
        "rigid_limit_eigenvalues": [[l.real, l.imag] for l in rigid_limit(par)],
    }


def regions_summary(m) -> dict:
    """Region fractions, disagreements and boundary differences of the maps."""
    xs, cs, xz, cz = m.xs, m.cs, m.xz, m.cz
    return {
        "grid": {"k1_over_k2": [float(xs[0]), float(xs[-1]), len(xs)], "c2": [0.0, m.c2_max, len(cs)]},
        "fraction_exact": region_fractions(m.EX), "fraction_energy_balance": region_fractions(m.EB),
        "fraction_exact_c_em_0": region_fractions(m.EX0),
        "fraction_energy_balance_c_em_0": region_fractions(m.EB0),
        "disagreement_fraction": float(np.mean(m.EX != m.EB)),
        "disagreements": disagreements(m.EX, m.EB, xs, cs),
        "boundary_difference": boundary_difference(m.bnd),
        "c_em_effect": c_em_effect(m.EX, m.EX0, m.EB, m.EB0),
        "zoom": {"k1_over_k2": [float(xz[0]), float(xz[-1]), len(xz)], "c2": [0.0, m.c2_max, len(cz)],
                 "veering_k1_over_k2": m.x_veer,
                 "fraction_exact": region_fractions(m.EXz),
                 "fraction_energy_balance": region_fractions(m.EBz),
                 "disagreement_fraction": float(np.mean(m.EXz != m.EBz)),
                 "disagreements": disagreements(m.EXz, m.EBz, xz, cz),
                 "boundary_difference": boundary_difference(m.bnd_z)},
        "no_field": {
            "what": "current-fed motor: the lag removed (T = 0), so neither k_em nor p_equil; "
                    "c_em kept",
            "fraction_exact": region_fractions(m.EXnf),
            "fraction_energy_balance": region_fractions(m.EBnf),
            "disagreement_fraction": float(np.mean(m.EXnf != m.EBnf)),
            "rigid_group_growth_range_per_s": [float(m.Gnf["rigid"].min()), float(m.Gnf["rigid"].max())]},
    }


def unstable_summary(par: Params, rd: Readings, m) -> dict:
    """The unstable modes of the exact model, and what the energy balance says of the rigid one."""
    G, freq, unstable = m.G, m.freq, m.unstable
    u1 = undamped_modes(par, with_kem=True, reading=rd.k_em)
    return {
        "rigid_group_unstable_fraction_of_map": float(np.mean(G["rigid"] > 0)),
        "rigid_group_growth_range_per_s": [float(G["rigid"].min()), float(G["rigid"].max())],
        "rigid_group_oscillating_anywhere": bool((freq["f_rigid_exact_hz"] > 0).any()),
        "at_c2_table": unstable.groupby("mode")["re_per_s"].agg(["min", "max", "count"]).reset_index()
        .to_dict(orient="records") if len(unstable) else [],
        "energy_balance_of_field_held_rigid_mode": {
            "frequency_hz": u1[0].frequency, "c_bar": boundaries(par, rd)["rigid"],
            "note": "the paper applies the balance to the two elastic modes only; applied to "
                    "the k_em-held rigid mode it predicts an oscillating instability at this "
                    "frequency for any c2, while the exact roots are real"},
        "min_mac_exact_vs_kem_shapes": {
            n: float(freq[f"mac_{n}_exact_vs_kem_shape"].min()) for n in ("low", "high")},
    }


def csv_tables(m, checks, traces) -> dict[str, str]:
    """The CSV files: Fig. 5 data, boundaries, the region map, unstable modes, the checks and traces."""
    tables = {
        "frequencies.csv": m.freq.to_csv(index=False),
        "boundaries.csv": m.bnd.to_csv(index=False),
        "region_map.csv": map_frame(m.xs, m.cs, m.G, m.EX, m.EB, m.G0, m.EX0, m.EB0).to_csv(index=False),
        "unstable_modes.csv": m.unstable.to_csv(index=False),
        "time_domain_checks.csv": checks_frame(checks).to_csv(index=False),
        "boundaries_zoom.csv": m.bnd_z.to_csv(index=False)}
    for r, (t, X, q) in traces.items():
        df = pd.DataFrame(X, columns=["phi1", "phi2", "phi3", "w1", "w2", "w3", "T"], index=t)
        for name, v in q.items():
            df[f"q_{name}_re"] = np.real(v)
            df[f"q_{name}_im"] = np.imag(v)
        df.index.name = "time"
        tables[f"time_domain_{r}.csv"] = df.to_csv()
    return tables


def region_fractions(R) -> dict:
    """Share of the map cells in each region I-IV."""
    return {r: float(np.mean(R == r)) for r in REGIONS}


def disagreements(EX, EB, xs, cs) -> list[dict]:
    """Runs of disagreeing cells, per k1/k2 column, compressed into a list."""
    out = []
    for i, x in enumerate(xs):
        js = np.where(EX[:, i] != EB[:, i])[0]
        if len(js):
            out.append({"k1_over_k2": float(x), "c2_from": float(cs[js.min()]),
                        "c2_to": float(cs[js.max()]), "cells": int(len(js)),
                        "exact": sorted(set(EX[js, i])), "energy_balance": sorted(set(EB[js, i]))})
    return out


def boundary_difference(bnd: pd.DataFrame) -> dict:
    out = {}
    for n in ("low", "high"):
        eb, ex = bnd[f"c_{n}_eb"].values, bnd[f"c_{n}_exact"].values
        ok = np.isfinite(eb) & np.isfinite(ex) & (eb > 0)
        if ok.any():
            rel = np.abs(ex[ok] - eb[ok]) / eb[ok]
            k = int(np.argmax(rel))
            out[n] = {"max_relative_difference": float(rel[k]),
                      "at_k1_over_k2": float(bnd["k1_over_k2"].values[ok][k]),
                      "median_relative_difference": float(np.median(rel)),
                      "c_eb_there": float(eb[ok][k]), "c_exact_there": float(ex[ok][k])}
    return out


def c_em_effect(EX, EX0, EB, EB0) -> dict:
    f = region_fractions
    return {"exact": {r: [f(EX)[r], f(EX0)[r]] for r in REGIONS},
            "energy_balance": {r: [f(EB)[r], f(EB0)[r]] for r in REGIONS},
            "columns": ["c_em = Table 1", "c_em = 0"],
            "paper_claim": "without c_em region IV expands and region I shrinks",
            "claim_check": {
                "exact": {"IV_expands": bool(f(EX0)["IV"] > f(EX)["IV"]),
                          "I_shrinks": bool(f(EX0)["I"] < f(EX)["I"])},
                "energy_balance": {"IV_expands": bool(f(EB0)["IV"] > f(EB)["IV"]),
                                   "I_shrinks": bool(f(EB0)["I"] < f(EB)["I"])}},
            "cells_changed_exact": int(np.sum(EX != EX0)),
            "cells_changed_energy_balance": int(np.sum(EB != EB0))}


def map_frame(xs, cs, G, EX, EB, G0, EX0, EB0) -> pd.DataFrame:
    X, C = np.meshgrid(xs, cs)
    return pd.DataFrame({"k1_over_k2": X.ravel(), "c2": C.ravel(),
                         "region_exact": EX.ravel(), "region_energy_balance": EB.ravel(),
                         "growth_low": G["low"].ravel(), "growth_high": G["high"].ravel(),
                         "growth_rigid": G["rigid"].ravel(),
                         "region_exact_cem0": EX0.ravel(), "region_energy_balance_cem0": EB0.ravel(),
                         "growth_low_cem0": G0["low"].ravel(), "growth_high_cem0": G0["high"].ravel(),
                         "growth_rigid_cem0": G0["rigid"].ravel()})


def checks_frame(checks) -> pd.DataFrame:
    rows = []
    for c in checks:
        for m in c.get("modes", []) or [{}]:
            rows.append({"region": c["region"], "k1_over_k2": c.get("k1_over_k2"), "c2": c.get("c2"),
                         "mode": m.get("mode"), "growth_rate_sim": m.get("growth_rate_sim"),
                         "growth_rate_eig": m.get("growth_rate_eig"),
                         "relative_error": m.get("relative_error"),
                         "frequency_sim_hz": m.get("frequency_sim_hz"),
                         "frequency_eig_hz": m.get("frequency_eig_hz")})
    return pd.DataFrame(rows)


def jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    return obj
