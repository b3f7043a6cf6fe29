"""Serve the explorer page with a Bokeh server bound to one local address."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bokeh.server.server import Server

    from eeso.explore.core import Explorer

DEFAULT_ADDRESS = "127.0.0.1"
DEFAULT_PORT = 8765


def make_server(
    explorer: Explorer, *, port: int = DEFAULT_PORT, address: str = DEFAULT_ADDRESS
) -> Server:
    """A started (not yet looping) Bokeh server with the explorer at ``/``.

    Only pages served from ``address:port`` (or ``localhost:port``) may open its websocket.
    Raises OSError when the port is taken.
    """
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    from eeso.explore.app import build_document

    app = Application(FunctionHandler(partial(build_document, explorer=explorer)))
    server = Server(
        {"/": app},
        port=port,
        address=address,
        allow_websocket_origin=[f"{address}:{port}", f"localhost:{port}"],
        num_procs=1,
    )
    server.start()
    return server


def serve(
    explorer: Explorer,
    *,
    port: int = DEFAULT_PORT,
    address: str = DEFAULT_ADDRESS,
    open_browser: bool = True,
    on_ready: Callable[[str], None] | None = None,
) -> None:
    """Serve until interrupted; ``on_ready(url)`` is called once the port is listening."""
    server = make_server(explorer, port=port, address=address)
    url = f"http://{address}:{port}/"
    if on_ready is not None:
        on_ready(url)
    if open_browser:
        server.io_loop.add_callback(server.show, "/")
    try:
        server.io_loop.start()
    finally:
        server.stop()


__all__ = ["DEFAULT_ADDRESS", "DEFAULT_PORT", "make_server", "serve"]
