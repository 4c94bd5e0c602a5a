"""The motion video (issue 15): real MuJoCo offscreen rendering of real runs of the planar2
scenario (offline loop: real MuJoCo plant, real planner and learner), animation frame count and
content, the time budget, simple shapes for bodies without geoms, and no GL backend."""

from __future__ import annotations

import argparse
import itertools
import os
import subprocess
import sys

import numpy as np
import pytest
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.motion import clip_from_run, frame_times, sample_clip
from ilc_experiment.render import (
    RenderOptions,
    add_link_shapes,
    add_video_arguments,
    render_motion,
    render_scenario_motion,
    scene_spec,
    video_options,
)
from ilc_experiment.scenario import load_scenario
from PIL import Image

SMALL = RenderOptions(width=160, height=120, fps=10.0, time_budget_s=30.0, tiles=4)


@pytest.fixture(scope="module")
def planar2_clips(tmp_path_factory):
    """Iteration 0 (saturating) and iteration 1 of the planar2 scenario, offline. Skips when no
    GL backend renders and none can be installed here (not root: ``make gl`` installs them)."""
    sc = load_scenario("planar2_payload")
    res = run_offline(sc, 2, with_oracle=False)
    limits = sc.robot.limits.effort
    clips = [clip_from_run(f"iteration {i}", res.runs[i].run, limits) for i in (0, 1)]
    probe = render_scenario_motion(sc.params, clips, tmp_path_factory.mktemp("gl_probe"),
                                   RenderOptions(width=32, height=24, fps=2.0))
    if not probe.ok and os.geteuid() != 0:
        pytest.skip(probe.note)
    return sc, clips


def _frames(path) -> list[np.ndarray]:
    with Image.open(path) as im:
        out = []
        for k in range(im.n_frames):
            im.seek(k)
            out.append(np.asarray(im.convert("RGB"), dtype=np.int16))
        return out


def test_animation_has_one_frame_per_period_and_shows_the_motion(planar2_clips, tmp_path):
    sc, clips = planar2_clips
    video = render_scenario_motion(sc.params, clips, tmp_path, SMALL)
    assert video.ok, video.note
    expected = frame_times(clips, SMALL.fps)
    # frames at 0, 0.1, ... s up to the longer run's end (iteration 0 and 1 differ in length)
    assert len(expected) == int(np.floor(max(c.t[-1] for c in clips) * 10 + 1e-9)) + 1
    assert video.frames == len(expected) and video.fps == SMALL.fps and video.note == ""
    np.testing.assert_allclose(video.frame_times, expected)
    frames = _frames(video.animation)
    assert len(frames) == len(expected)
    # both views side by side (160 px each + 6 px gap), titles and torque bars below
    assert frames[0].shape[1] == 2 * 160 + 6 and frames[0].shape[0] > 120
    # the arm moves: most consecutive frames differ in each view, and the start and middle
    # poses differ a lot
    left, right = (slice(18, 18 + 120), slice(0, 160)), (slice(18, 18 + 120), slice(166, 326))
    for view in (left, right):
        diffs = [np.abs(a[view] - b[view]).mean() for a, b in itertools.pairwise(frames)]
        moving = [d for d, t in zip(diffs, expected[1:]) if t < clips[1].t[-1] - 0.25]
        assert np.mean(np.array(moving) > 0.05) > 0.8, diffs
        assert np.abs(frames[0][view] - frames[len(frames) // 2][view]).mean() > 1.0
    # iteration 0 saturates joint 1 for a stretch: the red of a saturated bar appears in the
    # left view's panel at some frame, and never at the first frame (at rest); WebP is lossy
    red = [np.sum(np.all(np.abs(f[140:, :160] - (214, 39, 40)) < 40, axis=-1)) for f in frames]
    sat0 = sample_clip(clips[0], expected)[2]
    assert red[0] == 0 and not sat0[0].any()
    assert any(r > 20 for r, s in zip(red, sat0) if s.any())
    strip = np.asarray(Image.open(video.filmstrip).convert("RGB"))
    assert strip.shape[0] > 4 * frames[0].shape[0] and strip.shape[1] == frames[0].shape[1]


def test_time_budget_lowers_the_frame_rate_and_says_so(planar2_clips, tmp_path):
    sc, clips = planar2_clips
    opt = RenderOptions(width=160, height=120, fps=60.0, time_budget_s=0.05, tiles=3)
    video = render_scenario_motion(sc.params, clips, tmp_path, opt)
    assert video.ok, video.note
    assert video.fps < 60.0 and "rendering budget" in video.note
    assert video.frames == len(frame_times(clips, video.fps)) == len(_frames(video.animation))
    assert video.frames < len(frame_times(clips, 60.0))


def test_bodies_without_geoms_get_capsules_along_the_links(tmp_path, planar2_clips):
    _, clips = planar2_clips
    # the planar2 arm as a URDF import without usable meshes gives it: bodies, no geoms; one
    # mesh geom whose file does not exist
    xml = """<mujoco><compiler angle="radian"/><asset><mesh name="m" file="missing.stl"/></asset>
      <worldbody><body name="base_link"><geom type="mesh" mesh="m"/>
        <body name="link1"><joint name="joint1" axis="0 1 0"/>
          <inertial pos="0.25 0 0" mass="4" diaginertia="0.001 0.08 0.08"/>
          <body name="link2" pos="0.5 0 0"><joint name="joint2" axis="0 1 0"/>
            <inertial pos="0.2 0 0" mass="2.5" diaginertia="0.001 0.03 0.03"/>
            <body name="tool0" pos="0.4 0 0"/></body></body></body></worldbody></mujoco>"""
    spec = scene_spec(xml, 160, 120)
    model = spec.compile()
    types = {spec.bodies[i].name: [int(g.type) for g in spec.bodies[i].geoms]
             for i in range(len(spec.bodies))}
    import mujoco

    cap, sph = int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_SPHERE)
    assert types["link1"] == [cap] and types["link2"] == [cap] and types["tool0"] == [sph]
    assert types["base_link"] == [sph]  # its mesh is gone; link1 starts at its origin
    assert model.nmesh == 0
    assert add_link_shapes(spec) == 0  # every body has a shape now
    video = render_motion(xml, clips, tmp_path, SMALL)
    assert video.ok, video.note
    first = _frames(video.animation)[len(_frames(video.animation)) // 2]
    assert np.ptp(first[18:138, :160]) > 50  # the arm is drawn, not an empty sky


def test_without_gl_backend_no_video_and_a_note(planar2_clips, tmp_path, monkeypatch):
    sc, clips = planar2_clips
    monkeypatch.setenv("MUJOCO_GL", "nosuchbackend")
    video = render_scenario_motion(sc.params, clips, tmp_path, SMALL)
    assert not video.ok and video.animation is None and video.filmstrip is None
    assert "no usable offscreen GL backend" in video.note and "nosuchbackend" in video.note
    assert not list(tmp_path.glob("motion.*"))


def test_bad_options_and_unknown_scenario_give_notes(planar2_clips, tmp_path):
    sc, clips = planar2_clips
    bad = render_motion("<mujoco/>", clips, tmp_path, RenderOptions(width=4))
    assert not bad.ok and "video size 4x300" in bad.note
    assert "no scenario" in render_scenario_motion({}, clips, tmp_path).note
    broken = dict(sc.params, **{"robot.description": "no_such_robot"})
    assert "cannot build the plant" in render_scenario_motion(broken, clips, tmp_path).note


@pytest.mark.parametrize(("module", "args", "message"), [
    ("ilc_experiment.experiment", ["--video-size", "400"], "--video-size must be WxH"),
    ("ilc_experiment.bag_report", ["--video-size", "8x8"], "video size 8x8 outside"),
])
def test_bad_video_options_are_usage_errors(module, args, message, tmp_path):
    """Both commands refuse bad video options before doing anything: exit 2, no traceback."""
    first = ["--mode", "offline"] if module.endswith("experiment") else [str(tmp_path)]
    proc = subprocess.run([sys.executable, "-m", module, *first, "--out", str(tmp_path / "out"),
                           *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr.strip().splitlines()[-1]
    assert "Traceback" not in proc.stderr and not (tmp_path / "out").exists()


@pytest.mark.parametrize(("args", "message"), [
    (["--video-fps", "0"], "video frame rate 0.0 outside"),
    (["--video-budget", "-1"], "video time budget must be > 0 s"),
    (["--video-size", "axb"], "--video-size must be WxH"),
])
def test_video_option_checks(args, message, capsys):
    p = argparse.ArgumentParser(prog="x")
    add_video_arguments(p)
    with pytest.raises(SystemExit) as exc:
        video_options(p, p.parse_args(args))
    assert exc.value.code == 2 and message in capsys.readouterr().err
    ok = video_options(p, p.parse_args(["--video-size", "64X48", "--video-fps", "5"]))
    assert (ok.width, ok.height, ok.fps) == (64, 48, 5.0)
    assert video_options(p, p.parse_args(["--no-video"])) is None
