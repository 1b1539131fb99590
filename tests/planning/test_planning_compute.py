"""The modelled compute meter: simulated flights must plan the same way on every run, however
loaded the machine (CI runs two test workers on two cores)."""

from __future__ import annotations

import pytest
import shipped_settings
from planning_scenes import wall_with_gap, world_of

from avoidd.planning.base import Path
from avoidd.planning.compute import CALL_S, ModelMeter, WallMeter, make_meter
from avoidd.planning.ompl_planner import OmplPlanner

START = (0.0, 0.0, -1.5)
GOAL = (6.0, 0.0, -1.5)


def _plan(meter, staged: bool, budget_s: float) -> Path:
    world = world_of(wall_with_gap(), START, GOAL, meter=meter)
    path = OmplPlanner(shipped_settings.planner(staged=staged)).plan(START, GOAL, world, budget_s)
    assert isinstance(path, Path), path
    return path


@pytest.mark.parametrize("staged", [True, False])
def test_the_same_seed_plans_the_same_path_in_the_same_modelled_time(staged):
    first, again = (_plan(ModelMeter(seed=7), staged, 0.3) for _ in range(2))
    assert first.points == again.points
    assert first.compute_ms == again.compute_ms > 0
    if not staged:  # staged, the grid search finds this path, and it draws no random numbers
        other = _plan(ModelMeter(seed=8), staged, 0.3)
        assert other.points != first.points


def test_an_optimising_planner_stops_when_its_modelled_budget_is_spent():
    # Thesis mode runs Informed-RRT* for the whole budget: it must stop on modelled time,
    # a little past the budget at most (the simplifier and checks after the solve).
    meter = ModelMeter()
    path = _plan(meter, staged=False, budget_s=0.2)
    assert 200.0 <= path.compute_ms <= 260.0
    assert meter.polls > 100 and meter.calls > 100


def test_the_wall_meter_counts_but_reads_the_clock():
    meter = WallMeter()
    world = world_of(wall_with_gap(), START, GOAL, meter=meter)
    before = meter.calls
    for _ in range(100):
        world.valid_point(*START)
    assert meter.calls == before + 100 and meter.seed() is None
    model = ModelMeter()
    world = world_of(wall_with_gap(), START, GOAL, meter=model)
    t0 = model.now()
    world.valid_point(*START)
    assert model.now() - t0 == pytest.approx(CALL_S)


def test_an_unknown_meter_kind_is_named():
    with pytest.raises(ValueError, match="'wall' or 'model'.*'fast'"):
        make_meter("fast")


def test_a_refinement_ends_as_soon_as_it_is_told_to_stop():
    # The planner process stops a refinement when a map waits; so does the simulator when
    # the next map is due. Without the stop, the optimiser spends its whole budget.
    meter = ModelMeter(seed=3)
    world = world_of(wall_with_gap(), START, GOAL, meter=meter)
    planner = OmplPlanner(shipped_settings.planner())
    path = planner.plan(START, GOAL, world, 0.3)
    assert isinstance(path, Path)
    spent = []
    for stop in (lambda: True, None):
        t0 = meter.now()
        planner.refine(path, world, 0.3, stop=stop)
        spent.append(meter.now() - t0)
    assert spent[0] < 0.02 and spent[1] >= 0.3
