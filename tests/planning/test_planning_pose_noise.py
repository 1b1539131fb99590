"""The position's noise, measured from the estimates: under noise the box facing its way
(margin_m beside the airframe) gives way to the disc swept at any yaw."""

from __future__ import annotations

import math

import numpy as np
import octomap
import pytest
import shipped_settings
from planning_scenes import RES, add_box, carve

from avoidd.mapping.snapshot import MapExport
from avoidd.planning.base import FailureKind, PlanningFailure
from avoidd.planning.pose_noise import PoseNoise
from avoidd.planning.replanner import Replanner, ReplanSettings

FIX_S, STEP_S = 0.1, 0.02  # a GPS fix every 0.1 s, read every 0.02 s


def _fly(noise: PoseNoise, sigma_m: float, seconds: float = 10.0, seed: int = 1) -> None:
    """A vehicle speeding up along a curve, its position held between noisy fixes."""
    rng = np.random.default_rng(seed)
    offset = np.zeros(3)
    for k in range(int(seconds / STEP_S)):
        t = k * STEP_S
        if k % round(FIX_S / STEP_S) == 0:
            offset = rng.normal(0.0, sigma_m, 3)
        true = np.array([0.2 * t * t, math.sin(t), -2.5])
        velocity = np.array([0.4 * t, math.cos(t), 0.0])
        noise.update(t, true + offset, velocity)


@pytest.mark.parametrize("sigma_m", [0.02, 0.1, 0.3])
def test_the_noise_is_measured_within_a_third(sigma_m):
    noise = PoseNoise()
    _fly(noise, sigma_m)
    assert abs(noise.std_m - sigma_m) < sigma_m / 3


def test_a_clean_estimate_has_no_noise_however_the_vehicle_moves():
    noise = PoseNoise()
    _fly(noise, 0.0)
    assert noise.std_m < 0.005


def test_a_gap_reanchors_instead_of_counting_the_distance_flown_as_noise():
    noise = PoseNoise()
    noise.update(0.0, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    noise.update(0.02, (0.02, 0.0, 0.0), (1.0, 0.0, 0.0))
    noise.update(5.0, (3.0, 4.0, 0.0), (1.0, 0.0, 0.0))
    assert noise.std_m < 0.005


class _NoPlanner:
    def plan(self, start, goal, world, budget_s):
        return PlanningFailure(FailureKind.NO_PATH_FOUND, "unused")


def _window_export() -> MapExport:
    """A wall across north at 3 m with a 1.2 x 1.2 m window centred on (0, -1.5): the box
    facing through fits it, the disc it sweeps at any yaw (1.13 m across) does not."""
    tree = octomap.OcTree(RES)
    carve(tree, (0.0, 0.0, -1.5))
    carve(tree, (6.0, 0.0, -1.5))
    w, x0, x1 = 0.6, 3.0, 3.2
    add_box(tree, (x0, -11.0, -4.0), (x1, -w - RES / 2, 0.5))
    add_box(tree, (x0, w + RES / 2, -4.0), (x1, 11.0, 0.5))
    add_box(tree, (x0, -w, -4.0), (x1, w, -1.5 - w - RES / 2))
    add_box(tree, (x0, -w, -1.5 + w + RES / 2), (x1, w, 0.5))
    return MapExport(tree.write(), RES, 0.0, 0, ((-10.0, -10.0, -4.0), (10.0, 10.0, 0.5)))


def _passes_window(replanner: Replanner) -> bool:
    replanner.on_map(_window_export())
    replanner.step(0.0)
    world = replanner.world
    assert world is not None
    return world.motion_valid((1.5, 0.0, -1.5), (4.7, 0.0, -1.5))


@pytest.mark.parametrize("sigma_m, passes", [(0.0, True), (0.3, False)])
def test_the_box_facing_its_way_is_checked_only_while_the_noise_fits_its_margin(sigma_m,
                                                                               passes):
    settings = ReplanSettings(shipped_settings.planner(footprint="oriented"))
    replanner = Replanner(settings, _NoPlanner())
    replanner.request(1, (1.5, 0.0, -1.5), (4.7, 0.0, -1.5))
    rng = np.random.default_rng(2)
    for k in range(200):
        here = np.array([1.5, 0.0, -1.5]) + rng.normal(0.0, sigma_m, 3) * (sigma_m > 0)
        replanner.progress((1.5, 0.0, -1.5), tuple(here), (0.0, 0.0, 0.0), now=k * FIX_S)
    assert _passes_window(replanner) is passes
