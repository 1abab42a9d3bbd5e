"""[design] reference, in SX: how the command x_i^c of each step is made (docs/designs.md, "Commands").

One strategy class per value, bound to a model and its state layout by the assembler
(cfgen.design.controller). The assembler's chain (a `controller.Chain`) asks it, for step i, for the
command x_i^c, its derivative x_i^c' and the filter error z_{i,1} - v_i, and for the filters' rates.

    filter:  x_i^c = z_{i,1},  x_i^c' = beta_i z_{i,2}                 every step (eq. 3)
    exact:   x_1^c = y_r,      x_1^c' = y_r' (r = (y_r, y_r')), no filter 1; steps 2..n as filter
"""

from __future__ import annotations

from typing import Any

import casadi as ca


def command_filter(z1, z2, v, beta, gamma):
    """Eq. 3: second-order command filter with input v; returns (z1', z2')."""
    return beta * z2, -2.0 * gamma * beta * z2 - beta * (z1 - v)


class Filter:
    """reference = "filter": y_r through command filter 1, alpha_{i-1} through filter i."""

    lag = 0  # the steps before the first filtered one (row r of z is filter r + 1 + lag)
    # its equations in the generated C's comments (templates/controller.c.j2 and .h.j2): the commands of
    # the chain, and what NAME_init_at's comment adds
    commands_doc = ("x_i^c = z_{i,1}, x_i^c' = beta_i z_{i,2}",)
    start_doc = ""

    def __init__(self, model: Any, layout: Any):
        self.model, self.layout, self.fp = model, layout, model.spec.filter
        self.rows = model.n - self.lag  # the command filters (inputs v of the linear block)

    def symbol(self) -> ca.SX:
        """The reference input of the controller's functions."""
        return ca.SX.sym("y_r")

    def signal(self) -> ca.SX:
        """The reference input as a function of the model's t (the reference_input Function)."""
        return self.model.y_r

    def first_input(self, r):
        """v_1, the input of step 1 (of filter 1)."""
        return r

    def read(self, st) -> tuple[list, list]:
        """(z_{.,1}, z_{.,2}) of a state vector holding the filters, by row."""
        if not self.rows:
            return [], []
        return self.layout.take(st, "z", 0), self.layout.take(st, "z", 1)

    def command(self, z, i: int, v, r) -> tuple[Any, Any, Any]:
        """(x_i^c, x_i^c', z_{i,1} - v_i) of step i (0-based), v its input."""
        z1, z2 = z
        row = i - self.lag
        return z1[row], self.fp.beta[i] * z2[row], z1[row] - v

    def errors(self, z, v) -> list:
        """z_{i,1} - v_i of every step, v the filters' inputs by row (0 where there is no filter)."""
        z1, _ = z
        return [0.0] * self.lag + [z1[row] - v[row] for row in range(self.rows)]

    def rates(self, z, v) -> list:
        """(z_{r,1}', z_{r,2}') of every filter row r, v its inputs by row (eq. 3)."""
        z1, z2 = z
        out: list = []
        for row in range(self.rows):
            i = row + self.lag
            out.extend(command_filter(z1[row], z2[row], v[row], self.fp.beta[i], self.fp.gamma[i]))
        return out


class Exact(Filter):
    """reference = "exact": step 1 takes r = (y_r, y_r') directly; filter 1 is absent (docs/designs.md)."""

    lag = 1
    commands_doc = ("x_1^c = r[0] = y_r, x_1^c' = r[1] = y_r' (no filter 1);  x_i^c = z_{i,1}, x_i^c' = beta_i z_{i,2} "
                    "(i >= 2)",)
    start_doc = " (no filter 1: x_1^c = r[0], x_1^c' = r[1])"

    def symbol(self) -> ca.SX:
        return ca.SX.sym("r", 2)

    def signal(self) -> ca.SX:
        return ca.vertcat(self.model.y_r, self.model.dy_r)

    def first_input(self, r):
        return r[0]

    def command(self, z, i: int, v, r) -> tuple[Any, Any, Any]:
        if i == 0:  # x_1^c = y_r, x_1^c' = y_r'; no filter error
            return r[0], r[1], 0.0
        return super().command(z, i, v, r)
