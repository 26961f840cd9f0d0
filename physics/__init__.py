"""physics: the paper's theory as pure functions, SI units, no I/O.

It imports numpy and scipy and nothing of this project (checked by the import contracts in
pyproject.toml, tests/test_layers.py). Callers turn its errors (:mod:`physics.errors`) into their own.

- :mod:`physics.theory`: Gamma, I, beta(Gamma/mu) of Eqs. (3)-(4), U of Eq. (5), dW^3/dt of Eq. (8)
  and its inversion mu(dW^3/dt).
- :mod:`physics.slider`: the event-accurate solid slider of Eq. (1), an independent route to beta.
- :mod:`physics.continuum`: the spreading PDE of Eq. (5) on a finite-volume grid, its initial profiles
  and stable time step, and the initial transient.
- :mod:`physics.frictionlaws`: mu(H) of Eq. (9), mu_P(I) and the law of Eq. (10).
- :mod:`physics.measures`: the one set of profile measures: second-moment width, flatness, the
  parabola profile of Eq. (6) and its polynomial fit, the W^3 line fit with its honest error.
- :mod:`physics.grains`: from grains to the packed-equivalent height profile h(x).
- :mod:`physics.grid`: uniform cell-centred grids and exact cell averages.
"""
