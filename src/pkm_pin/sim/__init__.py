"""Closed-loop simulation and run files."""

from .closed_loop import simulate
from .reading import Reading
from .runs import Metrics, Run, RunMeta

__all__ = ["Metrics", "Reading", "Run", "RunMeta", "simulate"]
