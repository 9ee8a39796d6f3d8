"""Stock and cost of a plan: the modules to hold so that every configuration can be built.

Configurations are built one after the other on the same gripper, so a module is needed as
often as the one configuration using it most uses it: per finger, and on both fingers
together (the left finger uses the mirror of each module of the right, so C_3 on the right
is C_4 on the left). Against the kit's counts (per finger) this says whether the kit
suffices; with the kit's prices it gives the cost of the finger set.
"""

from __future__ import annotations

from dataclasses import replace

from fingerplan.model import Kit
from fingerplan.results import Plan, Stock, StockItem

__all__ = ["stock_of", "with_stock"]


def stock_of(kit: Kit, configurations) -> Stock:
    """Return the modules to hold for configurations, with their cost where priced.

    Parameters
    ----------
    kit : Kit
    configurations : sequence of Configuration
    """
    pieces = [kit.base.name, *kit.names, kit.tip.name]
    per_finger = {kit.base.name: 1, kit.tip.name: 1}
    per_finger.update({n: int(c) for n, c in zip(kit.names, kit.counts, strict=True)})
    items = []
    for name in pieces:
        right = [c.right_modules.count(name) for c in configurations]
        left = [c.left_modules.count(name) for c in configurations]
        both = [r + lft for r, lft in zip(right, left, strict=True)]
        if not any(both):
            continue
        items.append(
            StockItem(
                module=name,
                right=max(right),
                left=max(left),
                total=max(both),
                kit=per_finger[name],
                price=kit.prices.get(name),
            )
        )
    if not kit.prices:
        return Stock(tuple(items))
    cost = sum(item.total * item.price for item in items if item.price is not None)
    unpriced = tuple(item.module for item in items if item.price is None)
    return Stock(tuple(items), kit.currency, float(cost), unpriced)


def with_stock(plan: Plan) -> Plan:
    """Return the plan with the stock and cost of its configurations."""
    return replace(plan, stock=stock_of(plan.kit, [c.configuration for c in plan.configurations]))
