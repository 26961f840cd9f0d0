"""The two command lines, on top of every layer: ``campaign`` (:mod:`cli.campaign`) and ``postprocess``
(:mod:`cli.postprocess`). One module per subcommand parses its arguments and calls one library function;
no physics, no file layout and no orchestration live here (a study that plans, runs and analyses is in
:mod:`studies`). Nothing imports these packages, and they do not import each other (pyproject.toml's
import contracts)."""
