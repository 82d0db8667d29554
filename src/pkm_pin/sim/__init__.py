"""Closed-loop simulation and run files."""

from .closed_loop import simulate
from .runs import Metrics, Run, RunMeta

__all__ = ["Metrics", "Run", "RunMeta", "simulate"]
