"""eeso: enhanced-extended-state-observer tracking control of wheeled mobile robots.

The public API (docs/reference/api.md):

>>> import eeso
>>> sc = eeso.load_scenario()                       # the paper scenario
>>> res = eeso.simulate(sc, controller="eeso")      # frozen Result  # doctest: +SKIP
"""

from eeso import _startup
from eeso._version import __version__

_startup.install()  # the eeso command only: Ctrl-C while importing is one line, exit 130

from eeso._jit import jitable  # noqa: E402
from eeso.api import simulate  # noqa: E402
from eeso.controllers import CONTROLLERS, Law, Method, get_controller, register_method  # noqa: E402
from eeso.embedded import Controller  # noqa: E402
from eeso.metrics import METRIC_NAMES, METRICS, Metric, Output, register_metric  # noqa: E402
from eeso.model import RobotParams  # noqa: E402
from eeso.observers import ObserverKind, Param, register_observer  # noqa: E402
from eeso.plants import PLANTS, PlantKind, register_plant  # noqa: E402
from eeso.response import ResponseInfo, response_info  # noqa: E402
from eeso.scenario import Scenario, ScenarioError, load_scenario, with_overrides  # noqa: E402
from eeso.sim import BatchResult, Result, simulate_batch  # noqa: E402
from eeso.sim.carry import freeze_builtin as _freeze_builtin  # noqa: E402

_freeze_builtin()  # what is registered now is built in; later members travel to workers

__all__ = [
    "CONTROLLERS",
    "METRICS",
    "METRIC_NAMES",
    "PLANTS",
    "BatchResult",
    "Controller",
    "Law",
    "Method",
    "Metric",
    "ObserverKind",
    "Output",
    "Param",
    "PlantKind",
    "ResponseInfo",
    "Result",
    "RobotParams",
    "Scenario",
    "ScenarioError",
    "__version__",
    "get_controller",
    "jitable",
    "load_scenario",
    "register_method",
    "register_metric",
    "register_observer",
    "register_plant",
    "response_info",
    "simulate",
    "simulate_batch",
    "with_overrides",
]
