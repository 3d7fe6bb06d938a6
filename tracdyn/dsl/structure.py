"""Structural analysis of an equation system: matching, diagnosis, BLT order.

Equations and unknowns are plain indices here; the caller keeps the meaning.
"""
from __future__ import annotations

from ..graph import strongly_connected_components


def maximum_matching(incidence: list[set[int]], n_unknowns: int) -> dict[int, int]:
    """Maximum bipartite matching (augmenting paths). ``incidence[e]`` is the
    set of unknowns in equation e. Returns {equation: unknown}."""
    match_u: dict[int, int] = {}          # unknown -> equation

    def augment(e, seen):
        for u in sorted(incidence[e]):
            if u in seen:
                continue
            seen.add(u)
            if u not in match_u or augment(match_u[u], seen):
                match_u[u] = e
                return True
        return False

    import sys
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * (len(incidence) + n_unknowns) + 100))
    try:
        for e in range(len(incidence)):
            augment(e, set())
    finally:
        sys.setrecursionlimit(limit)
    return {e: u for u, e in match_u.items()}


def singular_parts(incidence: list[set[int]], n_unknowns: int, matching: dict[int, int]):
    """Dulmage-Mendelsohn style diagnosis of a system without a perfect matching.

    Returns (over_eqs, over_unknowns, under_eqs, under_unknowns): the equations
    reachable by alternating paths from unmatched equations (too many equations
    for those unknowns), and the unknowns reachable from unmatched unknowns
    (too few equations for them).
    """
    eq_of = {u: e for e, u in matching.items()}
    # over-determined part: start at unmatched equations
    over_e = {e for e in range(len(incidence)) if e not in matching}
    over_u: set[int] = set()
    stack = list(over_e)
    while stack:
        e = stack.pop()
        for u in incidence[e]:
            if u not in over_u:
                over_u.add(u)
                m = eq_of.get(u)
                if m is not None and m not in over_e:
                    over_e.add(m)
                    stack.append(m)
    # under-determined part: start at unmatched unknowns
    eqs_with = [[] for _ in range(n_unknowns)]
    for e, us in enumerate(incidence):
        for u in us:
            eqs_with[u].append(e)
    under_u = {u for u in range(n_unknowns) if u not in eq_of}
    under_e: set[int] = set()
    stack = list(under_u)
    while stack:
        u = stack.pop()
        for e in eqs_with[u]:
            if e not in under_e:
                under_e.add(e)
                m = matching.get(e)
                if m is not None and m not in under_u:
                    under_u.add(m)
                    stack.append(m)
    return over_e, over_u, under_e, under_u


def blt_blocks(incidence: list[set[int]], matching: dict[int, int]) -> list[list[int]]:
    """Strongly connected components of the matched system in evaluation
    order (every block only needs unknowns of earlier blocks). Each block is a
    list of equation indices."""
    eq_of = {u: e for e, u in matching.items()}
    n = len(incidence)
    deps = [sorted(eq_of[u] for u in incidence[e] if u != matching[e]) for e in range(n)]

    return [sorted(block) for block in strongly_connected_components(range(n), deps.__getitem__)]
