"""eeso: enhanced-extended-state-observer tracking control of wheeled mobile robots.

The public API (docs/reference/api.md):

>>> import eeso
>>> sc = eeso.load_scenario()                       # the paper scenario
>>> res = eeso.simulate(sc, controller="eeso")      # frozen Result  # doctest: +SKIP
"""

from eeso import _startup
from eeso._version import __version__

_startup.install()  # the eeso command only: Ctrl-C while importing is one line, exit 130

from eeso.api import simulate  # noqa: E402
from eeso.controllers import CONTROLLERS, get_controller  # noqa: E402
from eeso.embedded import Controller  # noqa: E402
from eeso.metrics import METRIC_NAMES  # noqa: E402
from eeso.model import RobotParams  # noqa: E402
from eeso.response import ResponseInfo, response_info  # noqa: E402
from eeso.scenario import Scenario, ScenarioError, load_scenario, with_overrides  # noqa: E402
from eeso.sim import BatchResult, Result, simulate_batch  # noqa: E402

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
