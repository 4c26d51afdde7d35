"""KOMO's names for the one forward kinematics of :mod:`hybrid.world.kinematics`.

KOMO features take a :class:`Chain` (the robot's compiled tree plus the virtual
6-DoF manipulation frame of paper section 4.2, so x_t in R^{n+6}) and its
batched :class:`KinState`; both are defined with the world model, so collision
queries, KOMO and the validator compute the same poses with the same code.
"""

from __future__ import annotations

from hybrid.world.kinematics import (
    MANIP,
    Chain,
    ChainJoint,
    KinState,
    cross,
    default_chain,
    skew_neg_matmul,
)

__all__ = ["MANIP", "Chain", "ChainJoint", "KinState", "cross", "default_chain", "skew_neg_matmul"]
