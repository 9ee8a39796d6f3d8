"""Every module sequence of a kit, checked against a gripper's object-independent rules."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from fingerplan.geometry.checks import CheckResult, check_chains
from fingerplan.geometry.kinematics import Chains, forward_kinematics
from fingerplan.model import (
    Gripper,
    Kit,
    SequenceSet,
    enumerate_sequences,
    load_gripper,
    load_kit,
)

__all__ = ["ConfigurationSet", "configurations"]


@dataclass(frozen=True, eq=False, slots=True)
class ConfigurationSet:
    """Every module sequence of a kit, checked against a gripper's object-independent rules.

    Attributes
    ----------
    kit, gripper
    sequences : SequenceSet
        All distinct sequences.
    checks : CheckResult
        Per sequence, the first rule it breaks.
    valid : Chains
        Kinematics of the sequences that pass every rule.
    seconds : float
        Time to enumerate, compute kinematics and check.
    """

    kit: Kit
    gripper: Gripper
    sequences: SequenceSet
    checks: CheckResult
    valid: Chains
    seconds: float

    def summary(self) -> dict:
        """Return the counts as a JSON-ready dict (keys as ``fingerplan configs --json``)."""
        return {
            "kit": self.kit.name,
            "gripper": self.gripper.name,
            "sequences": len(self.sequences),
            "valid": len(self.valid),
            "rejected": self.checks.counts(),
            "seconds": round(self.seconds, 4),
        }


def configurations(kit, gripper, grip: str = "outside") -> ConfigurationSet:
    """Enumerate a kit's sequences and keep those a gripper accepts regardless of the part.

    Parameters
    ----------
    kit : Kit or str
        A kit record, a built-in name or the path of a TOML file.
    gripper : Gripper or str
        Likewise.
    grip : {"outside", "inside", "both"}
        Which way the pads may face (``Settings.grip``): towards each other (the paper's),
        outwards (inside grips), or either.

    Returns
    -------
    ConfigurationSet
        Cached per kit, gripper contents and grip within a process (most plans of a session
        share them); ``seconds`` is then the time of the look-up.
    """
    kit, gripper = load_kit(kit), load_gripper(gripper)
    start = time.perf_counter()
    key = (*_fingerprint(kit, gripper), grip)
    if key in _CACHE:
        return dataclasses.replace(_CACHE[key], seconds=time.perf_counter() - start)
    sequences = enumerate_sequences(kit)
    chains = forward_kinematics(sequences)
    checks = check_chains(chains, gripper, grip=grip)
    valid = chains.subset(checks.valid)
    result = ConfigurationSet(kit, gripper, sequences, checks, valid, time.perf_counter() - start)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = result
    return result


_CACHE: dict = {}
_CACHE_SIZE = 8


def _fingerprint(kit: Kit, gripper: Gripper) -> tuple:
    """Everything the configurations depend on, as a hashable key."""
    parts = [kit.base, kit.tip, *kit.modules]
    geometry = b"".join(
        np.ascontiguousarray(getattr(m, a)).tobytes()
        for m in parts
        for a in ("box", "output_position", "output_rotation")
    )
    tip = kit.tip
    numbers = (
        gripper.stroke,
        gripper.jaw_closed_x,
        gripper.max_finger_length,
        gripper.projection_a,
        gripper.projection_b,
        gripper.housing.tobytes(),
    )
    return (
        tuple(m.name for m in parts),
        tuple(m.mirror for m in kit.modules),
        kit.counts.tobytes(),
        geometry,
        tip.pad_center.tobytes() + tip.pad_normal.tobytes() + tip.pad_size.tobytes(),
        numbers,
    )
