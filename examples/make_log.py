"""Write examples/medium_1khz.csv: a 1 kHz log of the Algorithm-1 experiment on the paper's
medium environment (k_e = 150 N/m), made by the toolbox's own simulator (exact samples of
u = −K0 ξ + v with the embedded default's K0 and exploration), with seeded Gaussian noise of
0.01 N on the logged force and 1e-4 m/s on the logged velocity.

    python examples/make_log.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hiac_design import default_config, sample_experiment, stage1_model
from hiac_design.stage1.from_log import log_header

OUT = Path(__file__).with_name("medium_1khz.csv")


def main() -> None:
    cfg = default_config()
    ad = cfg.adaptation
    model = stage1_model(cfg.environment, ad)
    x0 = np.concatenate([np.zeros(2 * model.n), ad.z0])
    t, xi, u = sample_experiment(model.A, model.B, ad.K0, x0,
                                 exploration=ad.exploration,
                                 duration=ad.intervals * ad.interval, sample_time=1e-3,
                                 u_noise=0.01, seed=0)
    rng = np.random.default_rng(1)
    xi = xi.copy()
    xi[:, :model.n] += 1e-4 * rng.standard_normal(xi[:, :model.n].shape)
    np.savetxt(OUT, np.column_stack([t, xi, u]), delimiter=",", fmt="%.17g",
               header=log_header(model.n, ad.p), comments="")


if __name__ == "__main__":
    main()
