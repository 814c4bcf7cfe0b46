"""Named settings of the constrained controller: one place for the values, used by Python, TOML and the CLI.

``paper`` is the controller as published (Section 3.2, the gain intervals of Eqs. 23-24, no option beyond the
paper). ``tuned`` is boundtrack's row of the latest full comparison (``boundtrack compare``, 2026-12-21: 1008
runs; docs/results.md, "Tuned values"): the best of a random search of 40 candidates on the comparison's separate
tuning set (random references, a far start, a polygon with sharp corners), as published there, to 4 significant
digits, with the floor planning the row runs with (``plan = 5`` s in every candidate). Both presets set the
same options, so a preset replaces whatever another one set.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

from boundtrack.core.params import DEFAULT_GAINS

#: The options each preset sets, by their names in :class:`~boundtrack.control.ConstrainedController` and in the
#: run specification's ``constrained`` controller kind.
PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType({
    "paper": MappingProxyType({"kv_min": DEFAULT_GAINS.kv_min, "kw_min": DEFAULT_GAINS.kw_min, "preview": None,
                               "speed_law": "paper", "direction": "forward", "observer": 0.0, "plan": 0.0}),
    "tuned": MappingProxyType({"kv_min": 0.913, "kw_min": 0.8474, "preview": 0.8919, "speed_law": "projected",
                               "direction": "reverse", "observer": 0.1716, "plan": 5.0}),
})


def preset(name: str) -> dict[str, Any]:
    """The options of preset ``name`` (a new dict); ``ValueError`` naming ``preset`` for an unknown name."""
    if name not in PRESETS:
        raise ValueError(f"preset: expected one of {', '.join(PRESETS)}, got {name!r}")
    return dict(PRESETS[name])
