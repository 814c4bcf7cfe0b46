"""Controllers: the paper's constrained tracker, its fixed-gain original, and the protocol they share."""

from boundtrack.control.base import Command, Controller, Status
from boundtrack.control.tracker import ConstrainedController, FixedGainController

__all__ = ["Command", "Controller", "Status", "ConstrainedController", "FixedGainController"]
