"""Directed graphs: strongly connected components and a topological order.

One implementation for the whole library: the block-lower-triangular (BLT)
sort of the modelling layer (``dsl.structure.blt_blocks``) and the master's
algebraic loops and Gauss-Seidel order (``master.plan``) both use it.

Nodes are any hashable values; the caller fixes the visiting order (the order
of ``nodes`` and of each node's successors), so the results are
deterministic: generated code and plans do not depend on hash order.
"""
from __future__ import annotations

from typing import Callable, Hashable, Iterable, Mapping, TypeVar

Node = TypeVar("Node", bound=Hashable)


def strongly_connected_components(nodes: Iterable[Node],
                                  successors: Callable[[Node], Iterable[Node]]
                                  ) -> list[list[Node]]:
    """Tarjan's algorithm (R. Tarjan, "Depth-first search and linear graph
    algorithms", SIAM J. Comput. 1, 1972), iterative so that large models do
    not hit the recursion limit.

    Depth-first searches start at ``nodes`` in the given order and follow
    ``successors(v)`` in the order it gives. Components are returned in the
    order Tarjan's algorithm completes them: a component comes after every
    component it reaches. With edges pointing from a node to what it needs,
    that is an evaluation order. Members of a component are listed in the
    order they leave the search stack.
    """
    index: dict[Node, int] = {}
    low: dict[Node, int] = {}
    stack: list[Node] = []
    on_stack: set[Node] = set()
    components: list[list[Node]] = []

    def visit(v: Node) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)

    for root in nodes:
        if root in index:
            continue
        visit(root)
        work = [(root, iter(successors(root)))]
        while work:
            v, pending = work[-1]
            for w in pending:
                if w not in index:
                    visit(w)
                    work.append((w, iter(successors(w))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:                                   # every successor of v done
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[v])
                if low[v] == index[v]:
                    component = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        component.append(w)
                        if w == v:
                            break
                    components.append(component)
    return components


def topological_order(n: int, after: Mapping[int, set[int]]) -> list[int]:
    """Nodes 0..n-1 ordered so that node i comes after every node in
    ``after[i]`` (Kahn's algorithm; ties go to the lowest index). A cycle is
    broken at its lowest index not yet placed, so every node appears once."""
    order: list[int] = []
    done: set[int] = set()
    while len(order) < n:
        ready = [i for i in range(n) if i not in done and after.get(i, set()) <= done]
        pick = ready[0] if ready else min(i for i in range(n) if i not in done)
        order.append(pick)
        done.add(pick)
    return order
