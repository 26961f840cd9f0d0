"""The paper's figures: the shared helpers (``base``: Agg canvas, PNG and SVG, units on every axis), one
module per figure family (``beta``: Fig. 3a; ``spreading``: Fig. 2; ``laws``: Fig. 3b-d), and the figures
of one campaign drawn from its results (``paper``)."""
