"""Ideal controller: true state and true ``D`` (exact feedback linearisation)."""

from eeso.controllers.base import IdealController

IDEAL_CONTROLLER = IdealController()
