"""The super-twisting gain conditions of the paper (eq. 11 and det Q̃ > 0)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError


@dataclass(frozen=True)
class STConditions:
    """Super-twisting gain conditions of the paper (eq. 11 and det Q̃ > 0) for one joint.

    With the ST law written as u = k1 |s|^½ sign(s) + w, ẇ = k2 sign(s) (in eq. 20: k1 = K2,
    k2 = K3) and a perturbation bounded by ε|s|.
    """

    k1: float
    k2: float
    eps: float
    k1_bound: float
    k2_bound: float
    det_Q: float

    @property
    def ok(self) -> bool:
        return self.k1 > self.k1_bound and self.k2 > self.k2_bound and self.det_Q > 0

    def failures(self) -> list[str]:
        out = []
        if not self.k1 > self.k1_bound:
            out.append(f"k1 = {self.k1:g} must exceed 2 eps = {self.k1_bound:g}")
        if not self.k2 > self.k2_bound:
            out.append(f"k2 = {self.k2:g} must exceed k1 (5 eps k1 + 4 eps^2)/(2 (k1 - 2 eps))"
                       f" = {self.k2_bound:g}")
        if not self.det_Q > 0:
            out.append(f"det Q~ = {self.det_Q:g} must be > 0")
        return out


def check_super_twisting(k1: float, k2: float, eps: float) -> STConditions:
    """Evaluate eq. 11 (k1 > 2ε, k2 > k1(5εk1 + 4ε²)/(2(k1 − 2ε))) and det Q̃ > 0 (eq. 10),
    where Q̃ = k1/2 [[2k2 + k1² − (4k2/k1 + k1)ε, −k1 + 2ε], [−k1 + 2ε, 1]]."""
    if not (k1 > 0 and k2 > 0 and eps >= 0):
        raise ParameterError("super-twisting gains", (k1, k2, eps),
                             "need k1 > 0, k2 > 0, eps >= 0")
    k2_bound = np.inf if k1 <= 2 * eps else k1 * (5 * eps * k1 + 4 * eps**2) / (2 * (k1 - 2 * eps))
    a = 2 * k2 + k1**2 - (4 * k2 / k1 + k1) * eps
    b = -k1 + 2 * eps
    det = (k1 / 2) ** 2 * (a * 1.0 - b * b)
    return STConditions(float(k1), float(k2), float(eps), 2 * eps, float(k2_bound), float(det))
