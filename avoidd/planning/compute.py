"""Where planning's compute time comes from.

On board it is the wall clock (`WallMeter`). In the in-memory simulator it may instead be a
model of the work done (`ModelMeter`): collision checks are counted and priced, OMPL stops on
that priced time and its random numbers are seeded, so a simulated flight plans the same
paths at the same simulated times however loaded the machine is. The prices were fitted to
wall-clock solves on the development machine (2 cores, x86_64): a modelled flight plans
about as fast as a real one there, and exactly as fast on every run.

Every CollisionWorld counts its work on a meter; only the model turns the counts into time.
"""

from __future__ import annotations

import time

# Prices of the model, in seconds, fitted by least squares to 1700 planner steps of four
# worlds' missions (median error 8 %, 90th percentile 18 %, total within 1 %). A call
# carries what OMPL does around it (sampling, nearest neighbours, rewiring).
CALL_S = 30e-6  # one call into the collision world
STATE_S = 0.37e-6  # each state a call checks
CELL_S = 1.4e-9  # each grid cell rasterised, dilated or flooded
LEAF_S = 0.2e-6  # each map leaf parsed when a world is built
POLL_S = 1e-6  # each time OMPL asks whether to stop (about once per iteration)
# Each step a grid search tries: a gather and a compare, 1.8x a cell's price measured side by
# side in one run.
EDGE_S = 2.5e-9


class WallMeter:
    """Compute time is wall time; the counts are kept only for statistics."""

    deterministic = False

    def __init__(self) -> None:
        self.calls = 0
        self.states = 0
        self.cells = 0
        self.leaves = 0
        self.polls = 0
        self.edges = 0

    def now(self) -> float:
        return time.perf_counter()

    def seed(self) -> int | None:
        """A seed for OMPL's next solve, or None to leave its random numbers alone."""
        return None


class ModelMeter(WallMeter):
    """Compute time is the priced sum of the work counted so far."""

    deterministic = True

    def __init__(self, seed: int = 1) -> None:
        super().__init__()
        self._next_seed = max(1, int(seed))

    def now(self) -> float:
        return (self.calls * CALL_S + self.states * STATE_S + self.cells * CELL_S
                + self.leaves * LEAF_S + self.polls * POLL_S + self.edges * EDGE_S)

    def seed(self) -> int:
        seed, self._next_seed = self._next_seed, self._next_seed + 1
        return seed


def make_meter(kind: str, seed: int = 1) -> WallMeter:
    """`wall` or `model` (the in-memory simulator's choice; see the module docstring)."""
    if kind == "wall":
        return WallMeter()
    if kind == "model":
        return ModelMeter(seed)
    raise ValueError(f"compute must be 'wall' or 'model', not {kind!r}")
