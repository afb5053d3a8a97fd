"""Pinch-off through the Driver (liquid model, neck refinement, split): a liquid dumbbell, the
`pinch` preset's thread one wavelength long with its ripple reversed (radius 0.5 R at the middle,
1.5 R at the ends), 12 around, γ = ρ = R = 1. The full thread is `python -m tifluid_bench.bench_pinch pinch`."""
from dataclasses import replace

import numpy as np
import pytest

from tifluid_bench import bench_pinch
from tifluid.geometry import meshes
from tifluid.geometry import metrics
from tifluid.sim.driver import Driver


@pytest.fixture(scope="module")
def pinched():
    p = bench_pinch.pinch_preset(around=12, duration=4.0)
    p = replace(p, mesh=replace(p.mesh, length=2 * np.pi / 0.697, amplitude=-0.5))
    driver = Driver(p)
    start = meshes.signed_volume(driver.state.x, driver.faces)
    target = driver.scene.droplets[0].volume
    ratios = []   # (droplet count, the axis ratios of the two largest drops, by volume)
    while not driver.finished:
        driver.advance(1)
        if driver.state.step % 5 == 0:
            top, x = driver.scene.topology, driver.state.x
            m = sorted((metrics.shape_metrics(*top.droplet_mesh(d, x)) for d in range(top.n_droplets)),
                       key=lambda row: row["volume"])
            ratios.append((top.n_droplets, [row["axis_ratio"] for row in m[-2:]]))
    return driver, start, target, ratios


def test_the_neck_pinches_into_two_drops_that_keep_the_volume(pinched):
    driver, start, target, _ = pinched
    top, x = driver.scene.topology, driver.state.x
    splits = [e for e in driver.events if e["kind"] == "split"]
    assert splits and driver.state.time >= 4.0 - 1e-9            # it split, and ran on to the end
    volumes = sorted(meshes.signed_volume(*top.droplet_mesh(d, x)) for d in range(top.n_droplets))
    assert top.n_droplets >= 2 and abs(sum(volumes) / start - 1) < 0.01          # the 1%
    assert abs(volumes[-1] / volumes[-2] - 1) < 0.03                               # the two halves, alike
    # what the cuts let go (satellites under a ball of one edge's radius) is all that left the targets
    kept = sum(d.volume for d in driver.scene.droplets)
    assert abs((kept + sum(e["dropped_volume"] for e in splits)) / target - 1) < 1e-12
    assert abs(kept / target - 1) < 0.01


def test_the_drops_go_on_oscillating(pinched):
    ratios = pinched[-1]
    big = np.array([r for n, r in ratios if n >= 2])             # the two main drops' axis ratios
    assert len(big) > 10                                           # they were followed for a while (21 looks)
    assert (big.max(0) - big.min(0)).min() > 0.05                  # each one's shape swings
