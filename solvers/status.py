"""CP-SAT's status codes as the project's :class:`~fingerplan.model.status.PlanStatus`."""

from __future__ import annotations

from ortools.sat.python import cp_model

from fingerplan.model.status import PlanStatus

__all__ = ["CP_SAT_STATUS", "solver_status"]

CP_SAT_STATUS = {
    cp_model.OPTIMAL: PlanStatus.OPTIMAL,
    cp_model.FEASIBLE: PlanStatus.FEASIBLE,
    cp_model.INFEASIBLE: PlanStatus.INFEASIBLE,
    cp_model.MODEL_INVALID: PlanStatus.MODEL_INVALID,
    cp_model.UNKNOWN: PlanStatus.UNKNOWN,
}
"""CP-SAT status code -> plan status."""


def solver_status(code) -> PlanStatus:
    """Return the plan status of a CP-SAT status code (``UNKNOWN`` for any other)."""
    return CP_SAT_STATUS.get(code, PlanStatus.UNKNOWN)
