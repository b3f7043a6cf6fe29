"""Figures (matplotlib), kept beside the engine, never inside it.

``style`` holds what every figure shares: one colour per controller, used everywhere.
"""

from eeso.plotting.style import CONTROLLER_COLORS, controller_color, use_style

__all__ = ["CONTROLLER_COLORS", "controller_color", "use_style"]
