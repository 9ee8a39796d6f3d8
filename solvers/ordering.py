"""The order to set up configurations in: the open path of least changeover cost.

Exact by dynamic programming over subsets (Held-Karp) for up to :data:`EXACT_UP_TO`
configurations, nearest neighbour beyond; costs may be asymmetric (taking modules off is
quicker than mounting them), so the path is directed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

__all__ = ["EXACT_UP_TO", "best_order"]

EXACT_UP_TO = 10
"""Largest number of configurations ordered exactly (2^10 subsets x 10 ends)."""


def best_order(nodes: Sequence, cost: Callable) -> tuple[tuple, int, bool]:
    """Return the open path through every node of least total cost.

    Parameters
    ----------
    nodes : sequence
        Distinct, mutually comparable items (configuration indices).
    cost : callable
        ``cost(a, b) -> int``: the cost of going from ``a`` to ``b`` (integers, so that sums
        are exact).

    Returns
    -------
    (path, total, exact)
        The nodes in order, the sum of the costs along it, and whether the path is proven
        least (Held-Karp) rather than greedy. Among paths of equal cost the smallest
        sequence of nodes comes first, so the answer does not depend on the input order.
    """
    nodes = list(nodes)
    if len(nodes) <= 1:
        return tuple(nodes), 0, True
    table = {(a, b): cost(a, b) for a in nodes for b in nodes if a != b}
    n = len(nodes)
    if n <= EXACT_UP_TO:
        # Held-Karp over subsets: open path, any start.
        best: dict = {}
        for i, s in enumerate(nodes):
            best[(1 << i, i)] = (0, (s,))
        for mask in range(1, 1 << n):
            for last in range(n):
                if (mask, last) not in best:
                    continue
                c0, path = best[(mask, last)]
                for nxt in range(n):
                    if mask >> nxt & 1:
                        continue
                    key = (mask | 1 << nxt, nxt)
                    candidate = (c0 + table[(nodes[last], nodes[nxt])], (*path, nodes[nxt]))
                    if key not in best or candidate < best[key]:
                        best[key] = candidate
        full = (1 << n) - 1
        total, path = min(best[(full, i)] for i in range(n))
        return path, total, True
    path = [min(nodes)]
    left = set(nodes) - {path[0]}
    total = 0
    while left:
        nxt = min(left, key=lambda s: (table[(path[-1], s)], s))
        total += table[(path[-1], nxt)]
        path.append(nxt)
        left.remove(nxt)
    return tuple(path), total, False
