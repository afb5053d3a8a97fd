"""A run's camera, chosen before the first step from the preset: side-on to a collision, the whole
run in view, a thread laid along a wide frame, an explicit [render] angle kept. References: the
drops' ballistic motion worked by hand, the angle between the view and the drops' line from the
camera's eye, and pixels of the rendered frames."""
import dataclasses

import imageio.v3 as iio
import numpy as np
import pytest

from tifluid.config import presets
from tifluid.render import framing
from tifluid.sim import build, runner


def auto(preset, **render):
    """The preset with its camera angles left to the framing ("auto"), other [render] keys as given."""
    return dataclasses.replace(preset, render=dataclasses.replace(preset.render, azimuth=None, elevation=None,
                                                                  **render))


def pixels(camera, points, width, height):
    """Where `points` land in a width x height frame, through the camera's own view and projection."""
    p = np.c_[points, np.ones(len(points))] @ (camera.projection(width / height) @ camera.view_matrix()).T
    ndc = p[:, :2] / p[:, 3:]
    return np.c_[(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height]


def test_two_drops_meeting_unite_at_their_centre_of_mass_on_their_momentum():
    # collide's drops: 25 mm apart, closing at 4 cm/s, touching (within a tenth of a radius) at
    # 21 mm: after 0.1 s; then one drop of twice the volume moving at the mean velocity, 1 cm/s
    centres, velocities, radii = [[-0.0125, 0, 0], [0.0125, 0, 0]], [[0.03, 0, 0], [-0.01, 0, 0]], [0.01, 0.01]
    c, r = framing.droplet_paths(centres, velocities, radii, 1.5, samples=1500)
    t = np.linspace(0, 1.5, len(c))
    apart = r[:, 1] > 0
    assert t[apart].max() == pytest.approx(0.1, abs=2e-3)
    np.testing.assert_allclose(c[-1, 0], [0.01 * 1.5, 0, 0], atol=1e-12)
    assert r[-1, 0] == pytest.approx(2 ** (1 / 3) * 0.01, rel=1e-12) and r[-1, 1] == 0


def test_a_drop_reaching_a_wall_bounces_off_it_on_the_path_the_camera_frames():
    """bounce's drop, 1 mm at 0.3 m/s with its lowest point 0.02 mm above the floor: by hand, it
    reaches the floor at t = 0.02 mm / 0.3 m/s and rises from then on, never below it."""
    c, r = framing.droplet_paths([[0, 0, 0.00102]], [[0, 0, -0.3]], [0.001], 0.016, samples=1600,
                                 walls=[((0, 0, 0), (0, 0, 2))])
    z, t = c[:, 0, 2], np.linspace(0, 0.016, len(c))
    assert (z - r[:, 0]).min() >= -0.3 * 1e-5      # at most one sample (10 μs at 0.3 m/s) past it
    turn = t[np.argmin(z)]
    assert turn == pytest.approx(0.00002 / 0.3, abs=2e-5)
    assert z[-1] == pytest.approx(0.001 + 0.3 * (0.016 - 0.00002 / 0.3), rel=1e-3)


@pytest.mark.parametrize("name", ["collide", "merge", "merge-unequal"])
def test_a_collision_is_seen_side_on_with_both_drops_apart_in_frame_0(name):
    preset = auto(presets.load(name))
    scene, state = build.scene(preset)
    camera = runner.camera_for(preset, state.x)
    line = np.subtract(*[d.center for d in preset.droplets])
    view = camera.eye() - np.asarray(camera.target)
    angle = np.degrees(np.arccos(abs(view @ line) / np.linalg.norm(view) / np.linalg.norm(line)))
    assert angle > 89.0  # side-on: the line between the drops lies in the image plane
    r = preset.render
    px = pixels(camera, np.array([d.center for d in preset.droplets]), r.width, r.height)
    # the centres' separation on screen, against its side-on value: |Δ| over the frame's height at
    # the target's distance (a pinhole camera of vertical field fov)
    metres_per_px = 2 * camera.distance * np.tan(np.radians(r.fov) / 2) / r.height
    assert np.linalg.norm(px[1] - px[0]) == pytest.approx(np.linalg.norm(line) / metres_per_px, rel=0.1)


def test_an_explicit_angle_wins_and_the_other_is_chosen():
    preset = presets.load("collide")
    given = dataclasses.replace(preset, render=dataclasses.replace(preset.render, azimuth=45.0, elevation=None))
    camera = runner.camera_for(given, build.scene(given)[1].x)
    assert camera.azimuth == 45.0 and camera.elevation is not None
    both = dataclasses.replace(preset, render=dataclasses.replace(preset.render, azimuth=12.0, elevation=-7.0))
    camera = runner.camera_for(both, build.scene(both)[1].x)
    assert (camera.azimuth, camera.elevation) == (12.0, -7.0)


def test_a_thread_lies_along_a_wide_frame():
    preset = auto(presets.load("pinch"), width=960, height=200)
    x = build.scene(preset)[1].x
    camera = runner.camera_for(preset, x)
    px = pixels(camera, x, 960, 200)
    assert np.ptp(px[:, 0]) > 0.6 * 960  # the 38 R thread across most of the width
    assert px[:, 0].min() > 0 and px[:, 0].max() < 960 and px[:, 1].min() > 0 and px[:, 1].max() < 200
    thick = 2 * preset.mesh.radius / (2 * camera.distance * np.tan(np.radians(preset.render.fov) / 2) / 200)
    assert thick > 30  # pixels across the thread (12 in a 300 px square frame)


@pytest.mark.parametrize("name, sets, count", [
    ("squeeze", ["mesh.subdivisions=2", "run.duration=0.3"], 7),   # its l = 2 swing peaks near 0.19 s
    ("collide", ["mesh.subdivisions=2", "run.duration=0.15"], 4),  # the merge at about 0.1 s
])
def test_every_frame_of_a_run_keeps_the_drops_inside(name, sets, count, tmp_path):
    preset = auto(presets.load(name, sets + ["render.width=80", "render.height=80", "output.video=false",
                                             "output.fps=20"]))
    assert runner.run(preset, tmp_path, progress=False).status == "done"
    images = [iio.imread(p) for p in sorted((tmp_path / "frames").glob("*.png"))]
    assert len(images) == count  # frames at 0, 0.05, 0.1, ... s: the start and one per 1/fps
    for image in images:
        border = np.concatenate([image[:2].reshape(-1, 3), image[-2:].reshape(-1, 3),
                                 image[:, :2].reshape(-1, 3), image[:, -2:].reshape(-1, 3)])
        corner = image[0, 0].astype(float)
        assert np.abs(border - corner).max() <= 2, "a drop reaches the frame's edge"
        assert (np.abs(image.astype(float) - corner).max(axis=2) > 20).mean() > 0.05  # and the drops are there


@pytest.mark.parametrize("name", [p.stem for p in presets.shipped() if "report" not in presets.read_toml(p)])
def test_every_shipped_preset_frames_its_start_and_shows_a_collision_side_on(name):
    preset = presets.load(name)
    x = build.scene(preset)[1].x
    camera = runner.camera_for(preset, x)
    r = preset.render
    px = pixels(camera, x, r.width, r.height)
    assert px[:, 0].min() >= 0 and px[:, 0].max() <= r.width and px[:, 1].min() >= 0 and px[:, 1].max() <= r.height
    if preset.droplets and len(preset.droplets) == 2:  # as shipped, not only with the angles left "auto"
        line = np.subtract(*[d.center for d in preset.droplets])
        view = camera.eye() - np.asarray(camera.target)
        assert abs(view @ line) / np.linalg.norm(view) / np.linalg.norm(line) < np.sin(np.radians(1))
