"""The grid sizes every command and check uses, named once (``Design.grids``).

A module of its own, with no engine behind it, so that the command line's defaults can name
them without loading the engines.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Grids"]


@dataclass(frozen=True)
class Grids:
    """The grid sizes every command and check uses, named once (:attr:`Design.grids`).

    Stiffness grids cover the design's environment-stiffness range
    (:meth:`Design.stiffness_grid`); α grids run from 0 to 1 (:meth:`Design.alpha_grid`);
    δ grids are :meth:`Design.delta_grid`'s.
    """

    stiffness_sweep: int = 60    # the sign-off's ρ over the range (nominal and sampled)
    certificate: int = 21        # the implementation certificate's stiffness points
    box_certificate: int = 5     # the same, at each corner of the uncertainty box
    controller: int = 41         # the controller export's check (admittance, α = 1)
    tune_design: int = 5         # environments IPOPT sees
    tune_check: int = 25         # environments the tuned gains are checked on
    tune_coarse: int = 7         # the coarse start grid per gain
    alpha: int = 21              # α of the region figures and remedies: 0, 0.05, …, 1
    # δ grids: (start, stop, points) in seconds, or (first, last) multiples of t_s
    nominal_figure_delta: tuple[float, float, int] = (0.002, 0.1, 25)
    region_nominal_delta: tuple[float, float, int] = (0.002, 0.2, 21)
    implementation_delta_samples: tuple[int, int] = (2, 40)    # every k t_s (figures)
    region_implementation_delta_samples: tuple[int, int, int] = (2, 40, 20)
