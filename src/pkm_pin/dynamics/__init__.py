"""Rigid-body dynamics of closed-loop mechanisms: the tree with its closures, the constrained
plant, the integrators."""

from .integrators import INTEGRATORS
from .mechanism import Mechanism
from .plant import Friction, Plant, StepReport

__all__ = ["INTEGRATORS", "Friction", "Mechanism", "Plant", "StepReport"]
