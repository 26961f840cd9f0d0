"""``python -m cli.campaign``: the ``campaign`` command line."""
import sys

from cli.campaign import main

sys.exit(main())
