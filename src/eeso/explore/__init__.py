"""``eeso explore``: tune the loop live in the browser (a local Bokeh server app).

:mod:`eeso.explore.core` turns the page's controls into a validated scenario and runs it
(no browser needed); :mod:`eeso.explore.app` builds the page (its figures:
:mod:`eeso.explore.figures`); :mod:`eeso.explore.server` serves it on 127.0.0.1. Bokeh is
imported only by the last three (``pip install 'eeso[explore]'``).
"""

from eeso.explore.core import Explorer

__all__ = ["Explorer"]
