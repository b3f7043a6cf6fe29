"""``python -m eeso``: the ``eeso`` command line (the same as the installed ``eeso`` script)."""

from __future__ import annotations

from eeso.cli import main

if __name__ == "__main__":
    main()
