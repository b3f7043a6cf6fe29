"""eeso: enhanced-extended-state-observer tracking control of wheeled mobile robots.

The public API (SPEC §6):

>>> import eeso
>>> sc = eeso.load_scenario()                       # the paper scenario
>>> res = eeso.simulate(sc, controller="eeso")      # frozen Result  # doctest: +SKIP
"""

from eeso.api import simulate
from eeso.controllers import CONTROLLERS, get_controller
from eeso.embedded import Controller
from eeso.metrics import METRIC_NAMES
from eeso.model import RobotParams
from eeso.response import ResponseInfo, response_info
from eeso.scenario import Scenario, ScenarioError, load_scenario, with_overrides
from eeso.sim import BatchResult, Result, simulate_batch

__version__ = "0.2.0"

__all__ = [
    "CONTROLLERS",
    "METRIC_NAMES",
    "BatchResult",
    "Controller",
    "ResponseInfo",
    "Result",
    "RobotParams",
    "Scenario",
    "ScenarioError",
    "__version__",
    "get_controller",
    "load_scenario",
    "response_info",
    "simulate",
    "simulate_batch",
    "with_overrides",
]
