"""Surrogates with a known truth, the exact posterior on a grid, and an ask/tell driver for GrainLearning 2.0.5:
the comparison behind `campaign calibrate`'s choice of sampler (docs/calibration.md). From the research note's
scripts (/work/notes/calibration.md), kept as measured there; CMA-ES and the posterior are the project's own
(studies.calibration_sampler, studies.calibration_posterior), driven by bench/calibration/compare.py.

theta = (r, t) = (rolling_friction, tray_friction), r in [0, 0.3], t in [0.2, 1.0].
mu(H) is observed at H = 3, 6, 12 grain diameters with Gaussian noise sd S_OBS.
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np

H = np.array([3.0, 6.0, 12.0])          # heights in grain diameters
N_H = 8.0                                # decay length exp(-H/(N d)) (the paper has N ~ 7.8)
LO = np.array([0.0, 0.2])
HI = np.array([0.3, 1.0])
NAMES = ["rolling_friction", "tray_friction"]
S_OBS = 0.01
CHI2_2SIG = {1: 4.0, 2: 6.180, 3: 8.025}  # chi2_p quantile at 0.9545 (the 2-sigma probability)
EPS = 0.02                               # smoothing width of the kink


def softmin(a, b, eps=EPS):
    m = np.minimum(a, b)
    return m - eps * np.log(np.exp(-(a - m) / eps) + np.exp(-(b - m) / eps))


def mu_kink(theta):
    """Surrogate A: floor = smooth min(t, 0.2 + 0.9 r) (rolling- or slip-limited), thin-layer limit = t."""
    theta = np.atleast_2d(theta)
    r, t = theta[:, 0:1], theta[:, 1:2]
    mub = softmin(t, 0.2 + 0.9 * r)
    return mub + (t - mub) * np.exp(-H[None, :] / N_H)


def mu_unident(theta):
    """Surrogate B: mu does not depend on t at all."""
    theta = np.atleast_2d(theta)
    r = theta[:, 0:1]
    return 0.2 + 0.9 * r + 0.15 * np.exp(-H[None, :] / N_H) + 0.0 * theta[:, 1:2]


@dataclass
class Case:
    name: str
    model: callable
    truth: np.ndarray | None          # None: no theta reproduces the target
    target_mean: np.ndarray | None = None  # for out-of-reach: the noiseless target
    s_sim: float = 0.0                 # seed noise of one simulation (0: deterministic surrogate)

    def target(self, rng):
        base = self.model(self.truth)[0] if self.truth is not None else self.target_mean
        return base + rng.normal(0.0, S_OBS, size=H.size)

    def simulate(self, thetas, rng):
        mu = self.model(np.asarray(thetas))
        if self.s_sim:
            mu = mu + rng.normal(0.0, self.s_sim, size=mu.shape)
        return mu

    @property
    def s_eff(self):
        return float(np.hypot(S_OBS, self.s_sim))


CASES = {
    "A_kink": Case("A_kink", mu_kink, np.array([0.1, 0.45])),
    "A_kink_noisy_sim": Case("A_kink_noisy_sim", mu_kink, np.array([0.1, 0.45]), s_sim=0.01),
    "B_unident": Case("B_unident", mu_unident, np.array([0.1, 0.45])),
    "C_out_of_reach": Case("C_out_of_reach", mu_kink, None, target_mean=np.array([0.30, 0.34, 0.40])),
    "D_slip_limited": Case("D_slip_limited", mu_kink, np.array([0.2, 0.3])),
}


# ---------------------------------------------------------------- exact posterior (flat prior in the box)
_GR = np.linspace(LO[0], HI[0], 301)
_GT = np.linspace(LO[1], HI[1], 801)
_GRID = np.stack(np.meshgrid(_GR, _GT, indexing="ij"), -1).reshape(-1, 2)
_GRID_MU = {}


def exact_posterior(case: Case, y, s=S_OBS):
    """The posterior a perfect method reports: noise-free model, the target's noise s only."""
    if case.model not in _GRID_MU:
        _GRID_MU[case.model] = case.model(_GRID)
    chi2 = (((_GRID_MU[case.model] - y) / s) ** 2).sum(1)
    w = np.exp(-0.5 * (chi2 - chi2.min()))
    w /= w.sum()
    m = w @ _GRID
    d = _GRID - m
    cov = (w[:, None] * d).T @ d
    return m, cov, float(chi2.min())


# ---------------------------------------------------------------- stated-region bookkeeping
def inside(truth, m, cov, k=None):
    """Mahalanobis test of the stated 2-sigma ellipse, and the per-parameter +-2 sd tests."""
    p = len(m)
    d = truth - m
    try:
        md2 = float(d @ np.linalg.solve(cov, d))
    except np.linalg.LinAlgError:
        md2 = np.inf
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    return md2 <= CHI2_2SIG[p], np.abs(d) <= 2 * sd, md2


def wcov(x, w):
    w = w / w.sum()
    m = w @ x
    d = x - m
    return m, (w[:, None] * d).T @ d


# ---------------------------------------------------------------- GrainLearning ask/tell
class GlDriver:
    """GrainLearning 2.0.5's BayesianCalibration driven batch by batch (no callback).

    mu(H) is one observable over 3 'steps' (ctrl = H); scale_cov_with_max=True makes the
    likelihood covariance sigma * max(obs)^2, so the known noise is sigma_known = (s/max obs)^2.
    """

    def __init__(self, y_obs, n, seed, s, lo=LO, hi=HI, num_iter=10, ess_target=0.3, sigma_tol=None,
                 components=2):
        from grainlearning import BayesianCalibration
        from grainlearning.dynamic_systems import DynamicSystem
        self.sigma_known = float((s / np.max(y_obs)) ** 2)
        self.calib = BayesianCalibration.from_dict({
            "num_iter": num_iter,
            "callback": None,
            "system": {
                "system_type": DynamicSystem,
                "param_names": list(NAMES[:len(lo)]),
                "param_min": list(map(float, lo)),
                "param_max": list(map(float, hi)),
                "num_samples": n,
                "obs_data": [list(map(float, y_obs))],   # (n_obs=1, n_steps=3)
                "ctrl_data": list(map(float, H)),
                "obs_names": ["mu"],
                "ctrl_name": "H",
                "sigma_tol": self.sigma_known if sigma_tol is None else sigma_tol,
            },
            "inference": {
                "Bayes_filter": {"ess_target": ess_target, "scale_cov_with_max": True},
                "sampling": {"max_num_components": components, "random_state": None},
            },
            "save_fig": -1,
        })
        self.seed = seed
        self.proposal = None
        self.neg_root_events = 0

    def ask(self):
        inf, sys_ = self.calib.inference, self.calib.system
        if not inf.param_data_list:
            inf.initialize(sys_)            # Halton over the bounds (deterministic, unscrambled)
        return np.array(inf.param_data_list[-1])

    def _proposal_density(self, theta):
        """Density of the GMM that drew this batch (before it is retrained), up to a constant."""
        gmm = self.calib.inference.sampling
        if gmm.gmm is None:
            return np.ones(len(theta)) / len(theta)
        q = np.exp(gmm.gmm.score_samples(gmm.normalize(theta)))
        return q / q.sum()

    def tell(self, sim):
        """sim: (n_samples, n_H). Returns GrainLearning's own stop flag."""
        calib = self.calib
        inf, sys_ = calib.inference, calib.system
        sys_.param_data = inf.param_data_list[-1]
        sys_.num_samples = sys_.param_data.shape[0]
        sys_.set_sim_data(np.asarray(sim)[:, None, :])    # (samples, obs, steps)
        self.proposal = self._proposal_density(sys_.param_data)
        # GL 2.0.5 bug: regenerate_params keeps the secant root of its sample-count search as
        # num_samples_max, which can come out negative; the next resampling then asks the GMM for
        # 100*num_samples_max < 0 samples and sklearn raises ValueError. Clamp it (the value is only
        # the starting guess of that search).
        if sys_.num_samples_max <= 0:
            self.neg_root_events += 1
            sys_.num_samples_max = sys_.num_samples
        inf.solve(sys_)                                    # tempered SMC weights + GMM resample
        inf.sigma_list.append(sys_.sigma_max)
        self.native_post = inf.posterior.copy()
        self.theta = sys_.param_data.copy()
        stop = sys_.sigma_max <= sys_.sigma_tol
        calib.increase_curr_iter()
        return stop

    def native(self):
        """GL's own estimate: the tempered posterior of the last batch (mean, weighted covariance)."""
        return wcov(self.theta, self.native_post)

    def reweighted(self):
        """The last batch reweighted with GL's own filter at the known noise and the proposal density."""
        bf = copy.deepcopy(self.calib.inference.Bayes_filter)
        bf.data_assimilation_loop(self.sigma_known, self.calib.system, self.proposal)
        w = bf.get_posterior_at_time(-1)
        ess = 1.0 / np.sum(w ** 2)
        m, c = wcov(self.theta, w)
        return m, c, ess


