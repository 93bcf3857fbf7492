"""How noise, sampling and the number of intervals degrade Algorithm 1 (the ADP study).

Seeds that fail (rank, convergence, Y ⊁ 0) are NaN in the result and counted in its
``failed_seeds`` attribute; a median over seeds must say how many it is over (docs/adp.md).
"""

from __future__ import annotations

import numpy as np

from ..params import Adaptation, Environment
from .adp import learn
from .data import data_from_samples, sample_experiment

__all__ = []


def adp_error_study(environment: Environment, adaptation: Adaptation, *,
                    sample_times=(1e-3,), force_noise=(0.0, 0.01, 0.1),
                    velocity_noise=(0.0, 1e-4, 1e-3), intervals=(60, 200), seeds=(0, 1, 2),
                    method: str = "simpson"):
    """‖K − K*‖/‖K*‖ of Algorithm 1 on logged data, over sample time, noise and intervals.

    The experiment is sampled exactly at each sample time; seeded Gaussian noise is added to
    the logged force F_ev (standard deviation ``force_noise``, N; the paper's g_n has 0.1 N)
    and velocity ẋ (``velocity_noise``, m/s); the data (13) are formed by quadrature.
    Returns an :class:`xarray.DataArray` (sample_time, force_noise, velocity_noise,
    intervals, seed); NaN where Algorithm 1 refused or failed (rank, convergence, Y ⊁ 0).

    Parameters
    ----------
    environment : the environment (6).
    adaptation : the stage-1 settings (K0, exploration, weights).
    sample_times : the log's sample times (s).
    force_noise : standard deviations of the noise on F_ev (N).
    velocity_noise : standard deviations of the noise on ẋ (m/s).
    intervals : numbers of intervals l of (13).
    seeds : seeds of the noise.
    method : the quadrature of (13): "simpson", "trapezoid" or "held".

    Returns
    -------
    xarray.DataArray
        ‖K − K*‖/‖K*‖ over (sample_time, force_noise, velocity_noise, intervals, seed); NaN where
        Algorithm 1 refused or failed.

    Examples
    --------
    >>> from hiac_design import default_config
    >>> cfg = default_config()
    >>> from hiac_design import adp_error_study
    >>> err = adp_error_study(cfg.environment, cfg.adaptation, force_noise=(0.0,),
    ...     velocity_noise=(0.0,), intervals=(200,), seeds=(0,))
    >>> print(f"{float(err.max()):.0e}")
    8e-07
    """
    import xarray as xr

    from .lqr import lqr_target
    from .model import stage1_model

    ad = adaptation
    model = stage1_model(environment, ad)
    K_star = lqr_target(environment, ad).K
    x0 = np.concatenate([np.zeros(2 * model.n), ad.z0])
    shape = (len(sample_times), len(force_noise), len(velocity_noise), len(intervals),
             len(seeds))
    out = np.full(shape, np.nan)
    n = model.n
    for i, ts in enumerate(sample_times):
        for k, ell in enumerate(intervals):
            t, xi, u = sample_experiment(
                model.A, model.B, ad.K0, x0, exploration=ad.exploration,
                duration=ell * ad.interval, sample_time=ts)
            for s_i, seed in enumerate(seeds):
                rng = np.random.default_rng(seed)
                e_v = rng.standard_normal(xi[:, :n].shape)
                e_f = rng.standard_normal(u.shape)
                for jf, sf in enumerate(force_noise):
                    for jv, sv in enumerate(velocity_noise):
                        xi_n = xi.copy()
                        xi_n[:, :n] += sv * e_v
                        out[i, jf, jv, k, s_i] = _relative_error(
                            t, xi_n, u + sf * e_f, model, ad, K_star, method=method)
    return xr.DataArray(out, dims=("sample_time", "force_noise", "velocity_noise", "intervals",
                                   "seed"),
                        coords={"sample_time": list(sample_times),
                                "force_noise": list(force_noise),
                                "velocity_noise": list(velocity_noise),
                                "intervals": list(intervals), "seed": list(seeds)},
                        name="relative_error",
                        attrs={"long_name": "‖K − K*‖/‖K*‖", "quadrature": method,
                               "failed_seeds": int(np.isnan(out).sum()),
                               "note": "NaN: Algorithm 1 refused or failed for that seed; "
                                       "take medians with skipna=False or count them"})


def _relative_error(t, xi, u, model, ad: Adaptation, K_star, *, method: str) -> float:
    """‖K − K*‖/‖K*‖ of Algorithm 1 on one noisy log; NaN where it refused or failed."""
    from ..exceptions import HiacError

    try:
        d = data_from_samples(t, xi, u, interval=ad.interval, method=method)
        K = learn(d, model.Q, model.R, ad.K0, threshold=ad.threshold, Y0=ad.Y0,
                  max_iterations=100, estimator=ad.estimator).K
    except HiacError:
        return np.nan
    return float(np.linalg.norm(K - K_star) / np.linalg.norm(K_star))
