"""Where and when runs execute: the backends behind one Scheduler template (this machine's pool and SLURM),
the execution handle a study waits on, ``campaign submit``, ``status`` and ``cancel``, job arrays under
a site's limits (``chunks``), job scripts, the record of submissions, and cluster profiles."""
