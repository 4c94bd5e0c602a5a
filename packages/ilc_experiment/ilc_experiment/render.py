"""Offscreen MuJoCo rendering of runs: the motion video and filmstrip of the report.

:func:`render_motion` renders clips (:mod:`ilc_experiment.motion`) of the plant's MJCF side by
side with one camera, at ``RenderOptions.fps`` frames/s, into ``motion.webp`` (or ``.gif``) and
``filmstrip.png``. MuJoCo picks its GL backend when it is imported (``MUJOCO_GL``), so the
frames are drawn by a child process (``python -m ilc_experiment.render JOB_DIR``) started with
``MUJOCO_GL=egl``, then ``osmesa`` (or only the ``MUJOCO_GL`` already set): the runner keeps
its own MuJoCo import, a crashing GL driver cannot take the experiment down, and the child is
killed when it overruns its time budget. Without a working backend the result carries no files
and a note saying why; the report is written without the video.

The scene is the plant as simulated (:func:`scene_spec`): a body without any geom gets capsules
along its links (to each child body's origin) or a sphere, mesh geoms whose files cannot be
loaded are replaced the same way, plus a floor, a light and a sky. The camera
(:func:`fit_camera`) frames every body position of every frame; a planar arm is seen
perpendicular to its plane.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ilc_experiment.motion import MotionClip, frame_times, load_clips, sample_clip, save_clips

#: Exit code of the render process when no GL context can be created with its backend.
NO_GL_EXIT = 3
BACKENDS = ("egl", "osmesa")
#: Part of the budget kept for writing the filmstrip and the files, s.
ENCODE_RESERVE_S = 0.5
#: Encoding time of one animation frame as a fraction of its render time (measured under load).
ENCODE_SHARE = 0.6
#: Wall time the render process may take beyond its budget to start (imports, GL context), s.
STARTUP_ALLOWANCE_S = 30.0


@dataclass(frozen=True)
class RenderOptions:
    """Video of the report: each view ``width`` x ``height`` px, ``fps`` frames/s (lowered to
    fit ``time_budget_s`` s of rendering and encoding), ``tiles`` frames in the filmstrip."""

    width: int = 400
    height: int = 300
    fps: float = 12.0
    time_budget_s: float = 8.0
    tiles: int = 6

    def problem(self) -> str | None:
        """What is wrong with these options (None: usable)."""
        if not (16 <= self.width <= 1920 and 16 <= self.height <= 1080):
            return f"video size {self.width}x{self.height} outside 16x16 .. 1920x1080 px"
        if not (np.isfinite(self.fps) and 0.5 <= self.fps <= 60):
            return f"video frame rate {self.fps} outside 0.5 .. 60 frames/s"
        if not (np.isfinite(self.time_budget_s) and self.time_budget_s > 0):
            return f"video time budget must be > 0 s, got {self.time_budget_s}"
        if self.tiles < 1:
            return f"filmstrip tiles must be >= 1, got {self.tiles}"
        return None


@dataclass
class MotionVideo:
    """What :func:`render_motion` produced: files (None when not rendered) and how."""

    animation: Path | None = None
    filmstrip: Path | None = None
    note: str = ""
    backend: str = ""
    fps: float = 0.0
    frames: int = 0
    width: int = 0
    height: int = 0
    seconds: float = 0.0  # wall time of the render process, s (start-up included)
    frame_times: list[float] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.animation is not None


# --- scene -------------------------------------------------------------------------------------

def _link_radius(length: float) -> float:
    return float(np.clip(0.08 * length, 0.012, 0.045))


def add_link_shapes(spec) -> int:
    """Capsules along the links of every body without geoms (to each child body's origin), a
    sphere when it has no offset child; returns how many bodies got shapes."""
    import mujoco

    count = 0
    for body in spec.bodies:
        if body.name == "world" or len(body.geoms) > 0:
            continue
        offsets = [np.asarray(c.pos, float) for c in body.bodies
                   if np.linalg.norm(c.pos) > 1e-4]
        for off in offsets:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                          size=[_link_radius(float(np.linalg.norm(off))), 0, 0],
                          fromto=[0, 0, 0, *off.tolist()], rgba=[0.62, 0.72, 0.82, 1],
                          contype=0, conaffinity=0, group=1, density=0)
        if not offsets:
            payload = body.name == "payload"
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.035 if payload else 0.018,
                                                                  0, 0],
                          rgba=[0.95, 0.55, 0.1, 1] if payload else [0.4, 0.4, 0.4, 1],
                          contype=0, conaffinity=0, group=1, density=0)
        count += 1
    return count


def scene_spec(plant_xml: str, width: int, height: int):
    """MjSpec of the plant to render (see module docstring); raises ValueError when MuJoCo
    cannot load the plant even without its meshes."""
    import mujoco

    spec = mujoco.MjSpec.from_string(plant_xml)
    try:
        spec.compile()
    except Exception:  # mesh files missing (e.g. a URDF's package:// meshes): simple shapes
        spec = mujoco.MjSpec.from_string(plant_xml)
        for g in [g for b in spec.bodies for g in b.geoms
                  if g.type == mujoco.mjtGeom.mjGEOM_MESH]:
            spec.delete(g)
        for m in list(spec.meshes):
            spec.delete(m)
        try:
            spec.compile()
        except Exception as e:
            raise ValueError(f"MuJoCo cannot load the plant to render it: {e}") from None
    add_link_shapes(spec)
    spec.add_texture(name="ilc_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.93, 0.95, 0.98],
                     rgb2=[0.62, 0.68, 0.78], width=64, height=64)
    spec.worldbody.add_light(name="ilc_key", pos=[0.5, -1.0, 3.0], dir=[-0.15, 0.3, -1.0],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             diffuse=[0.6, 0.6, 0.6], castshadow=False)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.55, 0.55, 0.55]
    spec.visual.global_.offwidth = max(int(spec.visual.global_.offwidth), width)
    spec.visual.global_.offheight = max(int(spec.visual.global_.offheight), height)
    return spec


def body_positions(model, data, qs: np.ndarray) -> np.ndarray:
    """World positions (m) of every body but the world at each row of ``qs``, ``(F*nb, 3)``."""
    import mujoco

    pts = []
    for q in qs:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pts.append(data.xpos[1:].copy())
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def fit_camera(points: np.ndarray, fovy_deg: float = 45.0, aspect: float = 4 / 3
               ) -> dict[str, object]:
    """Free camera (lookat m, distance m, azimuth/elevation deg) framing ``points`` ``(P, 3)``
    in a ``aspect`` (width / height) image: perpendicular to the plane of a planar motion, else
    across the motion's main direction, from 25 deg above."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = 0.5 * (lo + hi)
    _, sv, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    normal = vt[-1]
    if sv[-1] < 0.05 * max(sv[0], 1e-12) and abs(normal[2]) < 0.7:
        forward = normal if normal[1] >= 0 else -normal  # look along the plane's normal
        azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
        elevation = -8.0
    else:
        main = vt[0][:2]
        azimuth = float(np.degrees(np.arctan2(main[1], main[0]))) + 90.0 \
            if np.linalg.norm(main) > 1e-6 else 135.0
        elevation = -25.0
    az, el = np.radians(azimuth), np.radians(elevation)
    fwd = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    rel = points - center
    tan_half = np.tan(np.radians(fovy_deg) / 2)
    half_w = max(float(np.max(np.abs(rel @ right))), 0.05)
    half_h = max(float(np.max(np.abs(rel @ up))), 0.05)
    near = float(np.max(-(rel @ fwd)))  # how far points stick out toward the camera
    distance = 1.12 * max(half_h / tan_half, half_w / (tan_half * aspect)) + max(near, 0.0)
    return {"lookat": center.tolist(), "distance": float(distance), "azimuth": azimuth,
            "elevation": elevation, "floor_z": float(lo[2])}


# --- the render process ------------------------------------------------------------------------

def _render_job(job_dir: Path) -> dict:
    """Render the job in ``job_dir`` (``scene.xml``, ``clips.npz``, ``job.json``); returns the
    result record. Run in the child process, with ``MUJOCO_GL`` set."""
    try:
        import mujoco
    except Exception as e:  # MUJOCO_GL names a backend whose libraries are missing
        print(f"no GL backend ({os.environ.get('MUJOCO_GL', '')}): {e}", file=sys.stderr)
        sys.exit(NO_GL_EXIT)

    from ilc_experiment.filmstrip import (
        ViewState,
        animation_format,
        compose_frame,
        write_animation,
        write_filmstrip,
    )

    job = json.loads((job_dir / "job.json").read_text())
    opt = RenderOptions(**job["options"])
    clips = load_clips(job_dir / "clips.npz")
    deadline = float(job["deadline"])  # time.time() by which rendering and encoding should end
    spec = scene_spec((job_dir / "scene.xml").read_text(), opt.width, opt.height)
    model = spec.compile()
    data = mujoco.MjData(model)
    if model.nq != clips[0].q.shape[1]:
        raise ValueError(f"the plant has {model.nq} joints, the runs {clips[0].q.shape[1]}")
    times = frame_times(clips, opt.fps)
    cam_pts = np.concatenate([body_positions(model, data, sample_clip(c, times)[0])
                              for c in clips])
    cam = fit_camera(cam_pts, float(model.vis.global_.fovy), opt.width / opt.height)
    # floor just below everything the arm sweeps
    spec.worldbody.add_geom(name="ilc_floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
                            size=[4, 4, 0.05], pos=[cam["lookat"][0], cam["lookat"][1],
                                                    cam["floor_z"] - 0.06],
                            rgba=[0.83, 0.83, 0.8, 1], contype=0, conaffinity=0, group=0)
    model = spec.compile()
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, opt.height, opt.width)
    except Exception as e:  # no GL context with this backend
        print(f"no GL context ({os.environ.get('MUJOCO_GL', '')}): {e}", file=sys.stderr)
        sys.exit(NO_GL_EXIT)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = cam["lookat"]
    camera.distance, camera.azimuth, camera.elevation = (cam["distance"], cam["azimuth"],
                                                         cam["elevation"])
    names = clips[0].joint_names
    sampled = [sample_clip(c, times) for c in clips]

    def frame(k: int):
        views = []
        for c, (q, tau, sat) in zip(clips, sampled):
            data.qpos[:] = q[k]
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, camera)
            views.append(ViewState(c.label, renderer.render().copy(), tau[k], c.limits, sat[k]))
        return compose_frame(views, names, float(times[k]))

    # Time budget, coarse to fine: the frames of the requested rate are rendered in levels of
    # halving stride (every 2^K-th frame first, then the ones in between, ...). A level is
    # started only when its frames, and the encoding of everything rendered by then, fit
    # before the deadline at the cost per frame measured so far (ENCODE_SHARE of it per frame
    # for the encoding, ENCODE_RESERVE_S for the filmstrip and the files); the animation then
    # has the finest complete stride, at ``fps / stride``.
    n = len(times)
    stride = 1
    while (n - 1) // (2 * stride) >= 2:
        stride *= 2
    done: dict[int, object] = {}
    cost: list[float] = []
    level = stride
    while level >= 1:
        todo = [k for k in range(0, n, level) if k not in done]
        if cost and level < stride:
            c = float(np.median(cost))
            total = len(range(0, n, level))
            if time.time() + c * len(todo) + ENCODE_SHARE * c * total + ENCODE_RESERVE_S \
                    > deadline:
                break
        for k in todo:
            t0 = time.monotonic()
            done[k] = frame(k)
            if k > 0:  # frame 0 also warms the renderer up
                cost.append(time.monotonic() - t0)
        stride = level
        level //= 2
    frames = [done[k] for k in range(0, n, stride)]
    fps = opt.fps / stride
    times = times[::stride]
    renderer.close()
    anim = write_animation(frames, Path(job["out_dir"]) / f"motion.{animation_format()}", fps)
    strip = write_filmstrip(frames, Path(job["out_dir"]) / "filmstrip.png", opt.tiles)
    return {"animation": str(anim), "filmstrip": str(strip), "fps": fps, "frames": len(frames),
            "width": frames[0].width, "height": frames[0].height,
            "frame_times": times.tolist(),
            "note": "" if stride == 1 else
            f"frame rate lowered from {opt.fps:g} to {fps:.3g} frames/s (one frame in {stride}) "
            f"to stay within the {opt.time_budget_s:g} s rendering budget"}


def main(argv: list[str] | None = None) -> int:
    """Render process: ``python -m ilc_experiment.render JOB_DIR`` (writes JOB_DIR/result.json)."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m ilc_experiment.render JOB_DIR", file=sys.stderr)
        return 2
    job_dir = Path(args[0])
    try:
        result = _render_job(job_dir)
    except (ValueError, OSError) as e:
        print(f"render failed: {e}", file=sys.stderr)
        return 1
    (job_dir / "result.json").write_text(json.dumps(result))
    return 0


# --- the caller's side -------------------------------------------------------------------------

def _backends() -> list[str]:
    env = os.environ.get("MUJOCO_GL", "").strip().lower()
    return [env] if env else list(BACKENDS)


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else "no output"


def render_motion(plant_xml: str, clips: list[MotionClip], out_dir: Path,
                  options: RenderOptions | None = None) -> MotionVideo:
    """Render ``clips`` (same joints, in the plant's order) into ``out_dir``; never raises for a
    missing GL backend, a failing render or an overrun: the result then has no files and a
    note saying why."""
    options = options or RenderOptions()
    problem = options.problem()
    if problem:
        return MotionVideo(note=f"motion not rendered: {problem}")
    if not clips:
        return MotionVideo(note="motion not rendered: no run to show")
    try:
        return _launch(plant_xml, clips, Path(out_dir), options)
    except OSError as e:  # temporary files, the output directory
        return MotionVideo(note=f"motion not rendered: {e}")


def _launch(plant_xml: str, clips: list[MotionClip], out_dir: Path, options: RenderOptions
            ) -> MotionVideo:
    """The render process, with each backend in turn (see :func:`render_motion`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in ("motion.webp", "motion.gif", "filmstrip.png"):
        (out_dir / stale).unlink(missing_ok=True)
    tried = []
    t_call = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="ilc-render-") as tmp:
        job_dir = Path(tmp)
        (job_dir / "scene.xml").write_text(plant_xml)
        save_clips(job_dir / "clips.npz", clips)
        # the budget counts from here: process start-up, scene, frames and encoding
        (job_dir / "job.json").write_text(json.dumps({"options": asdict(options),
                                                      "deadline": time.time()
                                                      + options.time_budget_s,
                                                      "out_dir": str(out_dir.resolve())}))
        for backend in _backends():
            env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
            try:
                proc = subprocess.run([sys.executable, "-m", "ilc_experiment.render",
                                       str(job_dir)], env=env, capture_output=True, text=True,
                                      timeout=options.time_budget_s + STARTUP_ALLOWANCE_S)
            except subprocess.TimeoutExpired:
                return MotionVideo(note=f"motion not rendered: rendering with {backend} took "
                                        f"longer than {options.time_budget_s:g} s + "
                                        f"{STARTUP_ALLOWANCE_S:g} s start-up")
            if proc.returncode == 0 and (job_dir / "result.json").is_file():
                r = json.loads((job_dir / "result.json").read_text())
                return MotionVideo(animation=out_dir / Path(r["animation"]).name,
                                   filmstrip=out_dir / Path(r["filmstrip"]).name,
                                   note=r["note"], backend=backend, fps=r["fps"],
                                   frames=r["frames"], width=r["width"], height=r["height"],
                                   seconds=time.monotonic() - t_call,
                                   frame_times=r["frame_times"])
            if proc.returncode == 1:  # not a backend problem: another one fails the same way
                return MotionVideo(note=f"motion not rendered: {_last_line(proc.stderr)}")
            tried.append(f"{backend}: {_last_line(proc.stderr)} (exit {proc.returncode})")
    return MotionVideo(note="motion not rendered, no usable offscreen GL backend (install "
                            "libegl1 or libosmesa6, see docs/report.md): " + "; ".join(tried))


def render_scenario_motion(scenario_params: dict, clips: list[MotionClip], out_dir: Path,
                           options: RenderOptions | None = None) -> MotionVideo:
    """:func:`render_motion` of the scenario's true plant (robot + ``plant.*`` mismatch, as
    simulated); a note instead when the scenario is unknown or its plant cannot be built."""
    from robot_path.description import chain_tip
    from robot_path.params import robot_from_params
    from robot_sim.sim_params import mismatch_from_params
    from robot_sim.true_plant import make_plant_xml

    if not scenario_params:
        return MotionVideo(note="motion not rendered: the recording names no scenario "
                                "(robot unknown)")
    try:
        robot = robot_from_params(scenario_params)
        xml = make_plant_xml(robot.description, mismatch_from_params(scenario_params, robot.dof,
                                                                     chain_tip(robot.model)))
    except (ValueError, OSError) as e:  # every robot_path error is a ValueError
        return MotionVideo(note=f"motion not rendered: cannot build the plant: {e}")
    return render_motion(xml, clips, out_dir, options)


def add_video_arguments(parser: argparse.ArgumentParser) -> None:
    """``--no-video``, ``--video-size WxH``, ``--video-fps F``, ``--video-budget S``."""
    d = RenderOptions()
    g = parser.add_argument_group("motion video of report.html")
    g.add_argument("--no-video", action="store_true", help="do not render the motion")
    g.add_argument("--video-size", default=f"{d.width}x{d.height}", metavar="WxH",
                   help="size of each view, px (default %(default)s)")
    g.add_argument("--video-fps", type=float, default=d.fps, metavar="F",
                   help="frames per second of simulated time (default %(default)s)")
    g.add_argument("--video-budget", type=float, default=d.time_budget_s, metavar="S",
                   help="wall time for rendering, s; the frame rate is lowered to fit "
                        "(default %(default)s)")


def video_options(parser: argparse.ArgumentParser, args: argparse.Namespace
                  ) -> RenderOptions | None:
    """The options of :func:`add_video_arguments` (None with ``--no-video``); a bad value is a
    usage error (``parser.error``: one line, exit 2)."""
    if args.no_video:
        return None
    try:
        w, h = (int(x) for x in str(args.video_size).lower().split("x"))
    except ValueError:
        parser.error(f"--video-size must be WxH in pixels, e.g. 400x300, got "
                     f"'{args.video_size}'")
    opt = RenderOptions(width=w, height=h, fps=args.video_fps, time_budget_s=args.video_budget)
    problem = opt.problem()
    if problem:
        parser.error(problem)
    return opt


if __name__ == "__main__":
    sys.exit(main())
