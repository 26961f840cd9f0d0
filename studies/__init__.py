"""studies: work that plans, runs and analyses together, on top of campaign and postprocess.

The top layer below the command lines (docs/architecture.md): a study may use :mod:`physics`,
campaign's core and :mod:`postprocess`; nothing below imports a study, and a study imports no
command line (checked by the import contracts in pyproject.toml). ``cli/campaign/`` and
``cli/postprocess/`` call studies as they call the library.

Coming here: the fidelity ladder behind ``campaign ladder`` (issue 14: one driving point over rungs
of one knob each, DEM runs planned with campaign, analysed with postprocess, beside the continuum
model). The campaign report across runs analyses runs that exist, so it lives in postprocess
(``postprocess/report.py``).
"""
