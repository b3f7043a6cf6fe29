"""The package version, in one place below every other module.

The package face, the provenance of outputs and the generated C read it here.
"""

__version__ = "0.4.0"
