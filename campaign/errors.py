"""The exception hierarchy of campaign and postprocess.

Every message names the field, the bad value, the allowed range with units, and what to do.
The CLIs turn these into one line on stderr and exit code 2 (bad input) or 1 (a run failed).
"""


class CampaignError(Exception):
    """Base of every error this project raises on purpose."""


class SpecError(CampaignError, ValueError):
    """The spec (or a cluster profile, or a command-line value) is not acceptable."""


class RunError(CampaignError, RuntimeError):
    """A run or a backend could not do what was asked."""


class LayoutError(CampaignError, ValueError):
    """A campaign folder is missing, incomplete or not a campaign folder."""


class ReadError(CampaignError, ValueError):
    """A dump or profile file cannot be read as asked."""
