"""``python -m cli.postprocess``: the ``postprocess`` command line."""
import sys

from cli.postprocess import main

sys.exit(main())
