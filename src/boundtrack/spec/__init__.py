"""The run specification: what one run is, as validated data (see docs/spec.md).

* :class:`RunSpec` and its axes (:mod:`boundtrack.spec.models`): each ``kind`` with its own options, one
  default in one place, each model building the numeric object it describes.
* :func:`load_spec`, :func:`spec_from_dict`, :func:`with_changes` (:mod:`boundtrack.spec.files`): from shipped
  scenarios, TOML, JSON and a run's ``summary.json``; errors are one line naming the field.
"""

from boundtrack.spec.files import (
    PAPER_SCENARIOS,
    json_schema,
    load_spec,
    scenario_names,
    spec_from_dict,
    spec_to_json,
    with_changes,
)
from boundtrack.spec.models import (
    AXES,
    ActuatorPlantSpec,
    ConstrainedSpec,
    ControllerSpec,
    DisturbanceSpec,
    FixedSpec,
    GracefulSpec,
    KanayamaSpec,
    LimitsSpec,
    MetricsSpec,
    ModelPlantSpec,
    MPCSpec,
    MPPISpec,
    NMPCSpec,
    PlantSpec,
    PurePursuitSpec,
    RandomReference,
    ReferenceSpec,
    RPPSpec,
    RunOptions,
    RunSpec,
    kind_model,
    kinds,
)

__all__ = [
    "PAPER_SCENARIOS", "json_schema", "load_spec", "scenario_names", "spec_from_dict", "spec_to_json",
    "with_changes", "AXES", "ConstrainedSpec", "ControllerSpec", "DisturbanceSpec", "FixedSpec", "KanayamaSpec",
    "LimitsSpec", "MetricsSpec", "MPCSpec", "PlantSpec", "PurePursuitSpec", "RandomReference", "ReferenceSpec",
    "RunOptions", "RunSpec", "kind_model", "kinds", "ActuatorPlantSpec", "ModelPlantSpec", "GracefulSpec",
    "MPPISpec", "NMPCSpec", "RPPSpec",
]
