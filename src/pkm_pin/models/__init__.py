"""The Delta-like family: analytic kinematics, the paper's simplified model, tree assembly."""

from .kinematics import DeltaKinematics
from .simplified import SimplifiedModel
from .tree import TreeLayout, build_tree

__all__ = ["DeltaKinematics", "SimplifiedModel", "TreeLayout", "build_tree"]
