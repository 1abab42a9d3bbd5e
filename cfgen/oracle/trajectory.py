"""A closed-loop run of the oracle or of a compiled controller: times, states, inputs, reference, and how it
ended. The data every report reads (metrics, plots, verify), apart from the loops that make it
(cfgen.oracle.simulation)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cfgen.core.status import ERR_MASK, STATUS

REFUSED, SATURATED = ERR_MASK, STATUS["SATURATED"]


@dataclass
class Trajectory:
    t: np.ndarray       # (K+1,)
    x: np.ndarray       # (K+1, n)
    state: np.ndarray   # (K+1, 4n+1)
    u: np.ndarray       # (K+1,) sampled: u[k] applied over [t_k, t_k+dt), u[K] = output at t_K
    y_r: np.ndarray     # (K+1,)
    diverged: bool = False
    message: str = ""   # why the run stopped early, if it did
    evaluations: int = 0  # right-hand side evaluations of the continuous run's solver
    # sampled runs: the controller's status per sample (reference.OK, SATURATED or refused bits);
    # None for the continuous run, which has no runtime guard
    status: np.ndarray | None = None

    @property
    def refused(self) -> int | None:
        """Samples the controller refused (status & REFUSED), None for a continuous run."""
        return None if self.status is None else int(np.count_nonzero(self.status & REFUSED))

    @property
    def saturated(self) -> int | None:
        """Samples whose u the actuator limits clamped, None for a continuous run."""
        return None if self.status is None else int(np.count_nonzero(self.status == SATURATED))

    @property
    def y(self) -> np.ndarray:
        return self.x[:, 0]
