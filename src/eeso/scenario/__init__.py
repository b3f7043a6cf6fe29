"""Scenario files (TOML, docs/reference/contracts.md): schema, defaults (the paper scenario) and validation.

- :mod:`eeso.scenario.types`: value types, the documented limits and :class:`ScenarioError`;
- :mod:`eeso.scenario.schema`: one model per section, :class:`Scenario`
  (:mod:`eeso.scenario.reference_specs`: the ``[reference]`` types;
  :mod:`eeso.scenario.disturbance_specs`: the ``[disturbance]`` terms);
- :mod:`eeso.scenario.loading`: :func:`load_scenario`, dotted-key overrides;
- :mod:`eeso.scenario.errors`: :func:`format_error`, the messages of refused values;
- :mod:`eeso.scenario.toml`: :func:`scenario_toml`, the resolved scenario as a loadable file.
"""

from eeso.scenario.disturbance_specs import (
    TERMS,
    ConstantDist,
    Disturbance,
    OUDist,
    SineDist,
    SlipDist,
    StepDist,
    TermSpec,
)
from eeso.scenario.errors import format_error
from eeso.scenario.loading import (
    load_scenario,
    parse_value,
    read_toml,
    set_dotted,
    validate,
    with_overrides,
)
from eeso.scenario.reference_specs import (
    REFERENCES,
    CircleRef,
    CsvRef,
    LemniscateRef,
    LineRef,
    ReferenceSpec,
    WaypointsRef,
)
from eeso.scenario.schema import (
    Actuator,
    ControllerSection,
    GainSpec,
    Initial,
    NominalModel,
    Observer,
    PlantSection,
    Robot,
    Scenario,
    Sensor,
    Simulation,
)
from eeso.scenario.toml import resolved_scenario, scenario_toml, to_toml
from eeso.scenario.types import (
    MAX_DURATION,
    MAX_GAIN,
    MAX_MAGNITUDE,
    MAX_OBSERVER_GAIN,
    MAX_POINTS,
    MAX_SEED,
    MAX_STEPS,
    MAX_TERMS,
    TRACE_BYTES_PER_STEP,
    ScenarioError,
)

__all__ = [
    "MAX_DURATION",
    "MAX_GAIN",
    "MAX_MAGNITUDE",
    "MAX_OBSERVER_GAIN",
    "MAX_POINTS",
    "MAX_SEED",
    "MAX_STEPS",
    "MAX_TERMS",
    "TRACE_BYTES_PER_STEP",
    "Actuator",
    "CircleRef",
    "ConstantDist",
    "ControllerSection",
    "CsvRef",
    "Disturbance",
    "GainSpec",
    "Initial",
    "LemniscateRef",
    "LineRef",
    "NominalModel",
    "OUDist",
    "Observer",
    "PlantSection",
    "REFERENCES",
    "ReferenceSpec",
    "Robot",
    "Scenario",
    "ScenarioError",
    "Sensor",
    "Simulation",
    "SineDist",
    "SlipDist",
    "StepDist",
    "TERMS",
    "TermSpec",
    "WaypointsRef",
    "format_error",
    "load_scenario",
    "parse_value",
    "read_toml",
    "resolved_scenario",
    "scenario_toml",
    "set_dotted",
    "to_toml",
    "validate",
    "with_overrides",
]
