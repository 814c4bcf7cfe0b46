"""The corner-previewed reference (:func:`boundtrack.core.preview.corner_preview`) for a controller to track.

:class:`~boundtrack.control.ConstrainedController` takes it as its ``preview`` option; :class:`PreviewController`
puts it in front of any other controller.
"""

from __future__ import annotations

from boundtrack.control.base import Command, Controller, Pose
from boundtrack.core.preview import corner_preview
from boundtrack.core.reference import Reference


class PreviewCache:
    """``reference`` averaged over time around its corners (turns faster than ``trigger * w_max``, rad/s), so
    that a tracker starts turning before a corner instead of looping after it; computed once per reference
    object and kept. ``margin``, ``trigger``: see :func:`~boundtrack.core.preview.corner_preview`."""

    def __init__(self, w_max: float, *, margin: float = 0.5, trigger: float = 1.0) -> None:
        self.w_max, self.margin, self.trigger = float(w_max), float(margin), float(trigger)
        self._ref: Reference | None = None
        self._previewed: Reference | None = None

    def previewed(self, reference: Reference) -> Reference:
        """The reference to track in place of ``reference`` (same samples and times)."""
        if reference is not self._ref:
            self._previewed = corner_preview(reference, self.w_max, margin=self.margin, trigger=self.trigger)
            self._ref = reference
        assert self._previewed is not None
        return self._previewed


class PreviewController:
    """``inner`` fed with the corner-previewed reference (:class:`PreviewCache`); everything else (bounds,
    statuses) is ``inner``'s. For the constrained controller, use its own ``preview`` option instead."""

    def __init__(self, inner: Controller, w_max: float, *, margin: float = 0.5, trigger: float = 1.0) -> None:
        self.inner = inner
        self._cache = PreviewCache(w_max, margin=margin, trigger=trigger)
        self.w_max, self.margin, self.trigger = self._cache.w_max, self._cache.margin, self._cache.trigger
        self.name = inner.name
        self.sample_time = inner.sample_time
        self.limits = inner.limits

    def reset(self) -> None:
        """Forget the inner controller's state (the previewed reference is kept: it depends only on it)."""
        self.inner.reset()

    def warmup(self) -> None:
        """Warm the inner controller up."""
        self.inner.warmup()

    def previewed(self, reference: Reference) -> Reference:
        """The reference this controller tracks in place of ``reference``."""
        return self._cache.previewed(reference)

    def step(self, pose: Pose, reference: Reference, n: int) -> Command:
        """The inner controller's command at sample ``n`` of the previewed reference."""
        return self.inner.step(pose, self._cache.previewed(reference), n)
