"""The friction law across a campaign's runs: the frames' noise and the windows' covariance (``noise``),
generalised least squares with that covariance (``gls``), Eq. (9) with only what the runs pin (``height``),
mu_P(I), zeta and Eq. (10) on top of it (``inertial``), and the campaign's ``friction_law.json`` and
``law_windows.csv`` (``campaign_law``)."""
