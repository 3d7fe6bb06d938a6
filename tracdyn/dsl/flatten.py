"""Flattening: from a component tree to one flat set of equations.

* every declaration becomes a symbol named by its path;
* ``connect`` statements form connection sets; each set gives "potentials
  equal" and "flows sum to zero" (flows of the enclosing component's own
  connectors, seen from inside, count negative);
* an unconnected connector of a sub-component has zero flow;
* parameters bound to expressions of other parameters become calculated
  parameters;
* the export causality of the root's connectors decides which connector
  variables are FMU inputs and which are FMU outputs.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy

from .component import Component, Connector, Registry
from .declarations import Causality, VarInfo, declarations_of
from .errors import ModelError
from .functions import tame
from .symbolic import Assign, Check, Connect, Eq, Reinit, Sample, When, crossing


@dataclass
class FlatModel:
    """The flat, still acausal model of one exported component."""

    name: str
    root: Component
    registry: Registry
    equations: list[Eq]
    events: list
    checks: list[Check]
    inputs: list[sympy.Symbol] = field(default_factory=list)
    outputs: list[sympy.Symbol] = field(default_factory=list)
    fmu_name: dict[sympy.Symbol, str] = field(default_factory=dict)
    hidden: set = field(default_factory=set)

    @property
    def vars(self) -> dict[sympy.Symbol, VarInfo]:
        return self.registry.vars

    def where(self, symbol) -> str:
        info = self.vars.get(symbol)
        if info is None:
            return str(symbol)
        return f"{self.fmu_name.get(symbol, info.name)}"


def _origin(component: Component) -> str:
    cls = type(component).__name__
    return f"{component.path} ({cls})" if component.path else cls


def flatten(root: Component, causality: dict[str, str | None] | None = None,
            name: str | None = None) -> FlatModel:
    """Elaborate ``root`` and return its flat model.

    ``causality`` maps each connector of the root to an export causality name
    (see ``tracdyn.dsl.connectors``) or to ``None``/``"free"`` for a connector
    that stays unconnected (zero flow).
    """
    registry = Registry()
    root._elaborate("", registry)
    model_name = name or type(root).__name__
    equations: list[Eq] = []
    events: list = []
    checks: list[Check] = []
    connects: list[tuple[Component, Connect]] = []

    for comp in registry.components:
        origin = _origin(comp)
        for item in comp.equations():
            if isinstance(item, Connect):
                item.origin = origin
                connects.append((comp, item))
            elif isinstance(item, Eq):
                item.origin = origin
                equations.append(item)
            else:
                raise ModelError(f"{origin}: equations() returned {item!r}; expected Eq(...) "
                                 f"or connect(...)")
        for item in comp.events():
            if not isinstance(item, (When, Sample)):
                raise ModelError(f"{origin}: events() returned {item!r}; expected When or Sample")
            item.origin = origin
            events.append(item)
        for item in comp.checks():
            if not isinstance(item, Check):
                raise ModelError(f"{origin}: checks() returned {item!r}; expected Check")
            item.origin = origin
            checks.append(item)

    _tame(equations, events, checks)
    flat = FlatModel(model_name, root, registry, equations, events, checks)
    _parameter_bindings(flat)
    _connection_equations(flat, connects)
    _export_causality(flat, causality or {})
    return flat


# ---------------------------------------------------------------------------- helpers
def _tame(equations, events, checks):
    """sympy's Max/Min become the cheap binary maximum/minimum everywhere."""
    for eq in equations:
        eq.lhs, eq.rhs = tame(eq.lhs), tame(eq.rhs)
    for item in events:
        for action in item.actions:
            if isinstance(action, (Assign, Reinit)):
                action.expr = tame(action.expr)
        if isinstance(item, When):
            cond = item.condition
            if isinstance(cond, crossing):
                cond.expr = tame(cond.expr)
            else:
                item.condition = cond.func(tame(cond.lhs), tame(cond.rhs))
        else:
            item.period, item.offset = tame(item.period), tame(item.offset)
    for check in checks:
        check.condition = tame(check.condition)


def _parameter_bindings(flat: FlatModel):
    """A parameter modified with an expression becomes a calculated parameter."""
    for symbol, info in list(flat.vars.items()):
        if info.kind == "parameter" and isinstance(info.value, sympy.Basic) \
                and not info.value.is_number:
            bad = [s for s in info.value.free_symbols
                   if flat.vars.get(s) is None or flat.vars[s].kind not in ("parameter", "calculated")]
            if bad:
                raise ModelError(f"{info.component_class} {info.name}: a parameter can only be "
                                 f"bound to parameters, but {info.value} uses {sorted(map(str, bad))}")
            info.kind = "calculated"
            info.extra["binding"] = info.value
            eq = Eq(symbol, info.value)
            eq.origin = f"binding of {info.name}"
            flat.equations.append(eq)


def _side(scope: Component, element, flat: FlatModel):
    """'outside' for the scope's own connector/signal, 'inside' for one of a
    direct sub-component; anything else is an illegal connect."""
    if isinstance(element, Connector):
        owner_path = element.owner.path
        label = element.path
    elif isinstance(element, sympy.Symbol) and element in flat.vars:
        info = flat.vars[element]
        if info.kind not in ("input", "output"):
            raise ModelError(f"{_origin(scope)}: connect({element}, ...): {element} is a "
                             f"{info.kind}, only connectors and input/output signals can be "
                             f"connected")
        owner_path = info.component
        label = info.name
    else:
        raise ModelError(f"{_origin(scope)}: connect() takes connectors or signals, not {element!r}")
    if owner_path == scope.path:
        return "outside", label
    parent = owner_path.rsplit(".", 1)[0] if "." in owner_path else ""
    if parent == scope.path:
        return "inside", label
    raise ModelError(f"{_origin(scope)}: connect() may only join connectors of the component "
                     f"itself or of its direct sub-components; {label} is neither")


def _connection_equations(flat: FlatModel, connects):
    parent: dict = {}

    def find(key):
        while parent.setdefault(key, key) != key:
            parent[key] = parent[parent[key]]
            key = parent[key]
        return key

    elements: dict = {}
    signal_links = []
    for scope, c in connects:
        side_a, label_a = _side(scope, c.a, flat)
        side_b, label_b = _side(scope, c.b, flat)
        if isinstance(c.a, Connector) != isinstance(c.b, Connector):
            raise ModelError(f"{c.origin}: connect({label_a}, {label_b}) joins a connector and "
                             f"a signal")
        if isinstance(c.a, Connector):
            if type(c.a) is not type(c.b):
                raise ModelError(f"{c.origin}: connect({label_a}, {label_b}) joins a "
                                 f"{type(c.a).__name__} and a {type(c.b).__name__}")
            ka, kb = (id(c.a), side_a), (id(c.b), side_b)
            elements[ka] = (c.a, side_a)
            elements[kb] = (c.b, side_b)
            parent[find(ka)] = find(kb)
        else:
            signal_links.append((scope, c, (c.a, side_a, label_a), (c.b, side_b, label_b)))

    # connector sets -> potentials equal, flows sum to zero
    sets: dict = {}
    for key in elements:
        sets.setdefault(find(key), []).append(elements[key])
    for members in sets.values():
        members.sort(key=lambda m: m[0].path)
        first = members[0][0]
        origin = "connect(" + ", ".join(m[0].path for m in members) + ")"
        for pot_index, pot in enumerate(first.potentials()):
            for other, _ in members[1:]:
                eq = Eq(pot, other.potentials()[pot_index])
                eq.origin = origin
                flat.equations.append(eq)
        for flow_index, _ in enumerate(first.flows()):
            total = sum((1 if side == "inside" else -1) * conn.flows()[flow_index]
                        for conn, side in members)
            eq = Eq(total, 0)
            eq.origin = origin
            flat.equations.append(eq)

    # unconnected connectors of sub-components carry no flow
    connected_inside = {id(conn) for conn, side in elements.values() if side == "inside"}
    for conn in flat.registry.connectors:
        if conn.owner is flat.root or id(conn) in connected_inside:
            continue
        for f in conn.flows():
            eq = Eq(f, 0)
            eq.origin = f"unconnected {conn.path}"
            flat.equations.append(eq)

    # signals: one source (inner output or outer input) drives sinks
    driven: dict = {}
    for scope, c, a, b in signal_links:
        roles = []
        for sym, side, label in (a, b):
            kind = flat.vars[sym].kind
            source = (kind == "output" and side == "inside") or (kind == "input" and side == "outside")
            roles.append((source, sym, label))
        sources = [r for r in roles if r[0]]
        if len(sources) != 1:
            what = "two sources" if len(sources) == 2 else "no source"
            raise ModelError(f"{c.origin}: connect({a[2]}, {b[2]}) joins {what}; a signal "
                             f"connection needs exactly one output (or enclosing input) and one "
                             f"input (or enclosing output)")
        src, sink = (roles[0], roles[1]) if roles[0][0] else (roles[1], roles[0])
        if sink[1] in driven:
            raise ModelError(f"{c.origin}: input {sink[2]} is driven twice, by {driven[sink[1]]} "
                             f"and by {src[2]}")
        driven[sink[1]] = src[2]
        eq = Eq(sink[1], src[1])
        eq.origin = c.origin
        flat.equations.append(eq)

    for symbol, info in flat.vars.items():
        if info.kind == "input" and info.component != "" and symbol not in driven:
            raise ModelError(f"{info.component_class} {info.component}: input {info.name} is not "
                             f"connected")


def _export_causality(flat: FlatModel, causality: dict):
    root = flat.root
    own = [c for c in flat.registry.connectors if c.owner is root]
    names = {c.path: c for c in own}
    unknown = sorted(set(causality) - set(names))
    if unknown:
        raise ModelError(f"{flat.name}: no connector named {unknown}; its connectors are "
                         f"{sorted(names) or 'none'}")
    for conn in own:
        options = type(conn).causalities
        if conn.path not in causality:
            raise ModelError(f"{flat.name}: connector {conn.path} needs an export causality: "
                             f"one of {sorted(options)}, or None to leave it unconnected")
        choice = causality[conn.path]
        if choice in (None, "free"):
            for f in conn.flows():
                eq = Eq(f, 0)
                eq.origin = f"{conn.path} left unconnected"
                flat.equations.append(eq)
            continue
        if choice not in options:
            raise ModelError(f"{flat.name}: {choice!r} is not a causality of {conn.path} "
                             f"({type(conn).__name__}); use one of {sorted(options)}")
        spec: Causality = options[choice]
        variables = conn.variables()
        for vname in spec.inputs:
            sym = variables[vname]
            flat.inputs.append(sym)
            flat.vars[sym].extra["export"] = ("input", choice)
            if flat.vars[sym].kind == "flow":
                flat.vars[sym].extra["description"] = _flow_text(conn, "input")
        for vname in spec.outputs:
            sym = variables[vname]
            info = flat.vars[sym]
            if info.kind == "flow":
                out = sympy.Symbol(info.name + "#out", real=True)
                flat.registry.vars[out] = VarInfo(
                    name=info.name, decl=info.decl, kind="output",
                    component="", component_class=info.component_class,
                    connector=conn.path, value=None,
                    extra={"export": ("output", choice), "flow_of": sym,
                           "description": _flow_text(conn, "output")})
                eq = Eq(out, -sym)
                eq.origin = f"{conn.path} {choice}: output torque/force/current on the neighbour"
                flat.equations.append(eq)
                flat.outputs.append(out)
                flat.hidden.add(sym)
                flat.fmu_name[out] = info.name
            else:
                flat.outputs.append(sym)
                info.extra["export"] = ("output", choice)

    for symbol, info in flat.vars.items():
        if info.component == "" and info.connector is None:
            if info.kind == "input":
                flat.inputs.append(symbol)
            elif info.kind == "output":
                flat.outputs.append(symbol)
    for symbol, info in flat.vars.items():
        flat.fmu_name.setdefault(symbol, info.name)


_FLOW_TEXT = {
    "Flange": ("Torque acting on this component at {c} (from the connected component)",
               "Torque this component exerts on the component connected at {c}"),
    "FlangeT": ("Force acting on this component at {c} (from the connected component)",
                "Force this component exerts on the component connected at {c}"),
    "Pin": ("Current into this component at {c} (from the connected component)",
            "Current from this component into the component connected at {c}"),
}


def _flow_text(conn, role: str) -> str:
    """Description of an exported flow: its sign convention in words."""
    texts = _FLOW_TEXT.get(type(conn).__name__, ("Flow into this component at {c}",
                                                 "Flow into the component connected at {c}"))
    return texts[0 if role == "input" else 1].format(c=conn.path)
