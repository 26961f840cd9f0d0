"""The spec and its planning: every spec key, reading and checking a spec, one run's scene, the plan of a
campaign folder, its decks, what it costs, the friction the planner assumes, LIGGGHTS' measured
throughput, and the continuum model's prediction of every planned run (``campaign predict``)."""
