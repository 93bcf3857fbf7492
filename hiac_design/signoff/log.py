"""A sign-off from a robot log: the paper's pipeline, and how far its reading can be trusted.

``signoff --samples LOG`` learns the target from the log by Algorithm 1
(:func:`~hiac_design.stage1.from_log.learn_from_log`), reads the environment stiffness off
it by (61), chooses α* for that environment and signs the result. The report names the log
(path, SHA-256 of its bytes, time span, samples), the learned target and the bootstrap spread
of k_e and of K, and its ADP checks are on the log's data:

- the learned K against the LQR gain of the environment (61) reads off it (the learned C_d
  and K'_d must be those the ARE gives for that k_e; K_d agrees by construction);
- the spread of k_e and of K (:mod:`hiac_design.stage1.trust`: the bootstrap, and K on the
  even against the odd intervals): above :data:`SPREAD_LIMIT` the log does not pin the
  environment down and α* rests on a guess.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from ..config import Config, Switching
from ..exceptions import ParameterError
from ..params import Target
from ..stage1.trust import SPREAD_LIMIT  # the one limit of stage 1's trust
from .checks import Check

__all__ = ["learn_log", "log_checks", "signoff_config_from_log"]

# the learned K against the LQR gain of the environment it implies (relative)
LOG_ADP_LIMIT = 0.05


def learn_log(cfg: Config, path: str | Path):
    """Algorithm 1 on any log ``--samples`` takes: the toolbox's CSV, a ROS 2 bag or a
    libfranka log (:mod:`hiac_design.robots.logs`, through ``[robot]``'s kinematics and
    ``[log]``'s topics). Returns the :class:`LogLearning` and what the log is (path, SHA-256,
    kind, topics, span)."""
    from ..robots.logs import log_kind, read_robot_log
    from ..stage1.from_log import learn_from_log, learn_from_samples

    kind = log_kind(path)
    if kind is None:
        lg = learn_from_log(cfg.environment, cfg.adaptation, path)
        info = {"kind": "csv", "sha256": hashlib.sha256(Path(path).read_bytes()).hexdigest(),
                "topics": None, "u_source": "the log's u column"}
        return lg, info
    if cfg.robot is None:
        raise ParameterError(f"a {kind} log is mapped to the task axis by the robot's "
                             "kinematics: give a [robot] section", parameter="robot")
    from ..design import resolve

    rl = read_robot_log(path, setup=resolve(cfg).robot,
                        adaptation=cfg.adaptation, log=cfg.log,
                        sample_time=cfg.implementation.sample_time)
    lg = learn_from_samples(cfg.environment, cfg.adaptation, rl.t, rl.xi, rl.u, method="held",
                            biases=rl.biases)
    return lg, rl.info()


def signoff_config_from_log(cfg: Config, path: str | Path):
    """The configuration to sign (the learned target, the environment k_e of (61), α
    optimal), what the log is (a dict for the report) and its :class:`LogLearning`."""
    lg, src = learn_log(cfg, path)
    t = lg.target
    signed = cfg.replace(target=Target(t.inertia, t.damping, t.stiffness, t.reference_stiffness),
                         environment=cfg.environment.with_stiffness(lg.environment_stiffness),
                         switching=Switching(cfg.switching.period, "optimal"))
    one = lg.environment_stiffness.shape == (1, 1)
    info = {
        **src, "path": str(path),
        "span": list(src.get("span", lg.span)), "samples": lg.samples,
        "sample_time": lg.sample_time,
        "learned_target": t.to_dict(), "K": lg.result.K,
        "environment_stiffness": float(lg.environment_stiffness[0, 0]) if one
        else lg.environment_stiffness,
        "environment_stiffness_spread": lg.environment_stiffness_spread[:, 0, 0] if one
        else lg.environment_stiffness_spread,
        "K_spread": lg.K_spread, "relative_spread": lg.spread(),
        "bootstrap_failures": lg.bootstrap_failures, "trust": lg.trust.to_dict(),
    }
    return signed, info, lg


def log_checks(signed: Config, lg) -> list[Check]:
    """The ADP checks on the log's data (they replace the exact-data ADP check)."""
    from ..stage1.lqr import lqr_target

    K_star = lqr_target(signed.environment, signed.adaptation).K
    err = float(np.linalg.norm(lg.result.K - K_star) / np.linalg.norm(K_star))
    spread = lg.spread()
    worst = max(spread.values())
    why_adp = ("The learned target must be the optimum (27) of the environment it implies; "
               "if not, the log's data do not fit the stage-1 model.")
    why_spread = ("α* and the signed range rest on the k_e read off the log; a wide bootstrap "
                  "spread means the log does not pin it down.")
    more = ("log a longer experiment (more intervals) or a richer exploration signal, and "
            "check the force sensor's noise and the delay")
    return [
        Check("ADP on the log against the LQR of the environment it implies", err <=
              LOG_ADP_LIMIT, err, f"‖K_log − K*(k_e of (61))‖/‖K*‖ <= {LOG_ADP_LIMIT:g}",
              why_adp, kind="performance",
              detail=f"{len(lg.result.iterations) - 1} iterations, rank {lg.result.rank}, "
                     f"{lg.samples} samples; k_e = "
                     f"{float(np.asarray(lg.environment_stiffness).reshape(-1)[0]):.6g} N/m",
              remedy=more),
        Check("k_e and K from the log: spread (bootstrap, halves)", worst <= SPREAD_LIMIT,
              worst, f"5–95 % width / estimate and ‖K_even − K_odd‖/‖K‖ <= {SPREAD_LIMIT:g}",
              why_spread, kind="performance",
              detail=", ".join(f"{k}: {v:.3g}" for k, v in spread.items())
                     + f"; {lg.bootstrap_failures} of the resamples could not be learned; "
                       f"least-squares residual {lg.trust.relative_residual:.3g}, regressor "
                       f"condition {lg.trust.condition:.3g}",
              remedy=more),
    ]

