"""Running on this machine: the life of one run with LIGGGHTS (``runner``), its state file (``state``),
how it ended (``verdict``, from the screen output: ``thermo``), a damaged state rebuilt (``recovery``),
stopping its processes (``processes``), the claim lock (``claims``), the hosts and processes a state names
(``hosts``), and ``campaign run``'s pool of N runs at a time with its progress (``pool``, ``progress``)."""
