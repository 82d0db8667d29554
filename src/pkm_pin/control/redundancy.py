"""Redundancy projection of the torque of an over-actuated PKM (paper eq. 52)."""

from __future__ import annotations

import numpy as np


def redundancy_projection(Jinv: np.ndarray) -> np.ndarray:
    """Eq. 52: R = (J_mᵀ)⁺ J_mᵀ (n x n), with J_m = J⁻¹ (n x m, q̇ = J_m Ẋ).

    Γ* = R Γ keeps the part of Γ that moves the platform and removes the antagonistic
    (internal) part, which lies in the null space of J_mᵀ and only prestresses a redundantly
    actuated PKM. For a non-redundant robot (n = m) R is the identity.
    """
    JT = np.asarray(Jinv, dtype=float).T
    return np.linalg.pinv(JT) @ JT
