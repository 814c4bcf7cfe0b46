"""Controllers: the paper's constrained tracker, its fixed-gain original, and the protocol they share."""

from boundtrack.control.arrival import ArrivalSettings
from boundtrack.control.base import Command, Controller, Status
from boundtrack.control.presets import PRESETS
from boundtrack.control.preview import PreviewController
from boundtrack.control.tracker import ConstrainedController, FixedGainController

__all__ = ["ArrivalSettings", "Command", "Controller", "PRESETS", "PreviewController", "Status",
           "ConstrainedController", "FixedGainController"]
