"""The solvers' settings, derived from a run's :class:`~fingerplan.model.Settings`.

:class:`~fingerplan.solvers.cover.CoverSettings` (enumerated configurations) and
:class:`~fingerplan.solvers.cover_sequences.SequenceCoverSettings` (the sequence model) carry
only what their solver needs; the values come from the run's settings through the two
functions here, so a default is defined once, in ``Settings``.
"""

from __future__ import annotations

from fingerplan.model import Settings
from fingerplan.model.utility import ScoreRanges

from .cover import CoverSettings
from .cover_sequences import SequenceCoverSettings

__all__ = ["cover_settings", "sequence_cover_settings"]


def cover_settings(
    settings: Settings, *, pareto: bool = True, time_limit: float | None = None
) -> CoverSettings:
    """Return the settings of a family cover over enumerated configurations.

    Parameters
    ----------
    settings : Settings
    pareto : bool
        Also solve the Pareto front.
    time_limit : float, optional
        Seconds for the whole cover (default ``settings.time_limit``).
    """
    return CoverSettings(
        time_limit=settings.time_limit if time_limit is None else time_limit,
        workers=settings.workers,
        seed=settings.seed,
        max_configs=settings.max_configs,
        pareto=pareto,
    )


def sequence_cover_settings(
    settings: Settings, *, slots: int, ranges: ScoreRanges, time_limit: float
) -> SequenceCoverSettings:
    """Return the settings of one sequence-model solve with ``slots`` configurations.

    Parameters
    ----------
    settings : Settings
    slots : int
        Number of configuration slots K.
    ranges : ScoreRanges
        Ranges of the utility criteria (gripper and kit).
    time_limit : float
        Seconds for this solve.
    """
    return SequenceCoverSettings(
        slots=slots,
        weights=settings.weights.vector(),
        ranges=ranges,
        pre_grasp_margin=settings.pre_grasp_margin,
        table_clearance=settings.table_clearance,
        housing_clearance=settings.housing_clearance,
        time_limit=time_limit,
        workers=settings.workers,
        seed=settings.seed,
    )
