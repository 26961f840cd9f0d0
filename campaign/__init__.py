"""campaign: turn LIGGGHTS into a granular tribometer.

Plan a grid of vibrated sand-layer runs, run them locally or on SLURM, and hand the dumps to
:mod:`postprocess` for height profiles, spreading laws and effective friction.
"""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("campaign")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.1.0"
