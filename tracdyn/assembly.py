"""Assembly: a topology of tracdyn FMUs as one component, and one FMU.

Every FMU built by tracdyn names its component class and export modifiers in
its vendor annotation, so the instances of a topology can be rebuilt as
sub-components of one assembly: flange connections become ``connect`` of the
connectors, signal connections ``connect`` of the signals, parameter and
start values become modifiers, and inputs given from outside become inputs of
the assembly (a non-zero torque on a free flange through a TorqueSource).
The assembly is exported with the normal builder, so the co-simulation and
the monolithic solution integrate exactly the same equations.

This is the modelling side's view of a topology: it only reads it (the
instances, their FMUs' tracdyn annotation, the values, connections and
inputs). The master runs FMUs and knows nothing of components or of this
module.

    export = monolithic_export(drive, "DriveReference")    # an Export, for the builder
    mono = monolithic_topology(drive, "DriveReference")    # built; a one-instance Topology
"""
from __future__ import annotations

import hashlib
import importlib
import json
from pathlib import Path

from components.rotational.torque_source import TorqueSource

from .builder import build_fmu
from .dsl import Component, Input, connect, fmu
from .master import Signal, Topology, TopologyError

__all__ = ["monolithic_export", "monolithic_parts", "monolithic_topology"]


def _component_class(path: str):
    module, _, name = path.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise TopologyError(f"cannot import the component class {path} named by the FMU: {exc}")


def _attr(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _input_name(sig: Signal) -> str:
    return f"u_{sig.instance}_{sig.variable}".replace(".", "_")


def monolithic_parts(topology: Topology):
    """(sub-component specs, root input specs) of the monolithic assembly."""
    subs = {}
    for name, inst in topology.instances.items():
        ann = inst.info.tracdyn
        if not ann:
            raise TopologyError(f"{name}: {inst.info.path.name} was not built by tracdyn, so its "
                                f"equations are not known; the monolithic reference needs FMUs "
                                f"of our components")
        mods = dict(ann["modifiers"])
        mods.update({k: v for k, v in topology.values[name].items() if not k.startswith("solver.")})
        subs[name] = (_component_class(ann["class"]), mods)
    flow_inputs = {}
    for name, inst in topology.instances.items():
        for port in inst.info.connectors.values():
            if port.flow_is_input:
                flow_inputs[Signal(name, port.variables[port.flow])] = (name, port)
    roots = {}
    for sig, value in topology.inputs.items():
        if sig in flow_inputs:
            if not callable(value.value) and float(value.value) == 0.0:
                continue                                  # a free flange: zero flow
            inst, port = flow_inputs[sig]
            if port.kind != "Flange":
                raise TopologyError(f"{sig}: a given {port.kind} flow cannot be rebuilt "
                                    f"monolithically (only torques on rotational flanges)")
        roots[sig] = value
    return subs, roots, flow_inputs


def monolithic_export(topology: Topology, name: str = "Monolithic", **export_options):
    """An ``Export`` of the whole topology as one FMU (see module docstring).
    Inputs given from outside become FMU inputs named ``u_<instance>_<variable>``."""
    subs, roots, flow_inputs = monolithic_parts(topology)
    attrs = {"__module__": __name__,
             "__doc__": f"Monolithic reference of a topology of {len(subs)} FMUs."}
    for sig, value in roots.items():
        var = topology.variable(sig)
        start = value.at(topology.start_time)
        attrs[_input_name(sig)] = Input(start, unit=getattr(var, "unit", None) or "",
                                        description=f"Input {sig} of the co-simulation")
    links = list(topology.port_links)
    port_signals = {(c.source, c.target) for c in topology.connections if c.via}
    signal_links = [c for c in topology.connections if (c.source, c.target) not in port_signals]

    def subcomponents(self):
        out = {n: cls(**mods) for n, (cls, mods) in subs.items()}
        for sig in roots:
            if sig in flow_inputs:
                out[f"src_{_input_name(sig)}"] = TorqueSource()
        return out

    def equations(self):
        eqs = []
        for a, b in links:
            eqs.append(connect(_attr(getattr(self, a.instance), a.connector.name),
                               _attr(getattr(self, b.instance), b.connector.name)))
        for c in signal_links:
            eqs.append(connect(_attr(getattr(self, c.source.instance), c.source.variable),
                               _attr(getattr(self, c.target.instance), c.target.variable)))
        for sig in roots:
            root_input = getattr(self, _input_name(sig))
            if sig in flow_inputs:
                inst, port = flow_inputs[sig]
                src = getattr(self, f"src_{_input_name(sig)}")
                eqs.append(connect(root_input, src.tau))
                eqs.append(connect(src.flange, _attr(getattr(self, inst), port.name)))
            else:
                eqs.append(connect(root_input, _attr(getattr(self, sig.instance), sig.variable)))
        return eqs

    attrs["subcomponents"] = subcomponents
    attrs["equations"] = equations
    cls = type(name, (Component,), attrs)
    signature = json.dumps({
        "subs": {n: [f"{c.__module__}.{c.__qualname__}", m] for n, (c, m) in subs.items()},
        "links": [(str(a), str(b)) for a, b in links],
        "signals": [(str(c.source), str(c.target)) for c in signal_links],
        "inputs": sorted(str(s) for s in roots)}, sort_keys=True, default=float)
    options = {"stop_time": 1.0, "step_size": topology.step_size, **export_options}
    export = fmu(cls, name=name, **options)
    export.signature = hashlib.sha256(signature.encode()).hexdigest()
    export.source_file = __file__
    return export


def monolithic_topology(topology: Topology, name: str = "Monolithic", out_dir="fmus",
                        force: bool = False, **export_options) -> Topology:
    """Build the monolithic FMU and return a one-instance topology that runs
    it with the same inputs; its variables keep the co-simulation's names
    under the instance ``name`` (``"<name>.motor.flange_b.w"``)."""
    export = monolithic_export(topology, name, **export_options)
    path = build_fmu(export, Path(out_dir), force=force).path
    mono = Topology(step_size=topology.step_size, algorithm="gauss_seidel",
                    start_time=topology.start_time, fmu_tolerance=topology.fmu_tolerance)
    _, roots, _ = monolithic_parts(topology)
    inst = mono.add(name, path)
    for sig, value in roots.items():
        mono.set_input(inst[_input_name(sig)], value.value)
    return mono
