"""The robot model file: what the hybrid identification learned about a robot, for every path.

The payload, friction and armature the hybrid learner identifies belong to the robot, not to the
path. ``DIR/robot_model.yaml`` (written after a hybrid experiment) holds:

- the identified parameters (:class:`~robot_path.parametric.ParametricCorrection` labels, payload
  in the payload body frame) and their standard deviations;
- the sufficient statistic of the identification: the normal equations summed over every run
  (weighted rows ``A`` and mismatch ``b`` of ``ilc_learner.identification``: ``A'A``, ``A'b``,
  sample rows), so that a new experiment goes on accumulating where this one stopped and several
  files merge by adding them (each path weighted by the information its runs carried);
- ``residual_std`` per joint, N m: the RMS of the converged correction alpha on the learned
  paths, i.e. the torque the identified model does not explain there (link masses, ripple,
  Stribeck), which no identification predicts on a path it has not seen;
- provenance: robot, scenarios, path waypoints, number of runs, date (UTC).

A model refuses a robot of another name, joint set, payload body or torque limits (the row
weights of its normal equations are the inverse torque limits): :class:`ModelFileError`.

**Uncertainty.** With the weighted rows' residual variance ``s_w^2 = mean_j (residual_std_j /
effort_j)^2`` the parameter covariance is ``s_w^2 H^-1`` (``H`` the regularized ``A'A`` of the
identification), in the payload *joint* frame of the regressor; :func:`parameter_std` gives it
in the label order (payload in the body frame). The residual along a path is correlated, so this
covariance is optimistic; the margin below therefore adds the residual itself.

**Torque margin** (:func:`torque_margin`, ``planner.model_margin`` = k standard deviations): per
joint ``k * sqrt(residual_std_j^2 + max_s y_j(q(s), 0, 0)' C y_j(q(s), 0, 0))``, N m, with ``y_j``
the regressor row of joint j (gravity part, at rest on the new path's points) and ``C`` the
covariance. The planner subtracts it from the torque limits of the plan that has no correction
alpha for the path yet (iteration 0 of a new path), so that what the model cannot predict on that
path (the residual, of standard deviation ``residual_std``, and the parameter error) stays inside
the limits with k-sigma confidence; from iteration 1 on, alpha has measured the path and the plan
uses the full limits.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from ilc_learner.identification import ParametricIdentifier
from robot_path.parametric import (
    NormalEquations,
    ParametricCorrection,
    payload_joint,
    transform_phi,
)
from robot_path.path import JointPath
from robot_path.robot_model import RobotModel

MODEL_FILE = "robot_model.yaml"
FORMAT = 1


class ModelFileError(ValueError):
    """A robot model file is malformed or does not fit the robot it is used with."""


@dataclass(frozen=True)
class Provenance:
    """Where a model's data come from: scenarios, path waypoints (rad, flat per path), number
    of learned runs, creation date (ISO 8601, UTC), files it merged."""

    scenarios: tuple[str, ...] = ()
    paths: tuple[tuple[float, ...], ...] = ()
    runs: int = 0
    date: str = ""
    sources: tuple[str, ...] = ()


@dataclass(frozen=True)
class RobotModelFile:
    """A robot's identification (see the module docstring).

    Attributes:
        robot: robot name (``RobotModel.name``).
        joint_names, payload_body: the identification's joints and payload body.
        effort_limits: ``(n,)`` N m, torque limits whose inverses weight the rows.
        regularization: the identification's ``rho`` (``learner.id_regularization``).
        samples: weighted sample rows summed.
        atb: ``(p,)`` ``A'b``; ata: ``(p, p)`` ``A'A`` (p = 10 + 3n).
        residual_std: ``(n,)`` N m, see the module docstring.
        provenance: :class:`Provenance`.
    """

    robot: str
    joint_names: tuple[str, ...]
    payload_body: str
    effort_limits: np.ndarray
    regularization: float
    samples: int
    atb: np.ndarray
    ata: np.ndarray
    residual_std: np.ndarray
    provenance: Provenance = field(default_factory=Provenance)

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        p = 10 + 3 * n
        for name, shape in (("effort_limits", (n,)), ("atb", (p,)), ("ata", (p, p)),
                            ("residual_std", (n,))):
            arr = np.asarray(getattr(self, name), float)
            if arr.shape != shape:
                raise ModelFileError(f"robot model '{self.robot}': {name} has shape {arr.shape}"
                                     f", expected {shape} for {n} joints")
            if not np.isfinite(arr).all():
                raise ModelFileError(f"robot model '{self.robot}': {name} is not finite")
            object.__setattr__(self, name, arr)
        if self.samples < 0 or (self.residual_std < 0).any():
            raise ModelFileError(f"robot model '{self.robot}': negative samples or residual")

    # ------------------------------------------------------------------ fit to a robot
    def problem_with(self, robot: RobotModel, payload_body: str) -> str:
        """'' if this model fits ``robot`` with ``payload_body``, else why not (one line)."""
        if self.robot != robot.name:
            return f"it is a model of robot '{self.robot}', not '{robot.name}'"
        if tuple(self.joint_names) != robot.joint_names:
            return (f"it identifies joints {list(self.joint_names)}, the robot has "
                    f"{list(robot.joint_names)}")
        if self.payload_body != payload_body:
            return (f"its payload body is '{self.payload_body}', learner.payload_body is "
                    f"'{payload_body}'")
        if not np.allclose(self.effort_limits, robot.limits.effort, rtol=1e-9, atol=0):
            return (f"it was identified with torque limits {self.effort_limits.tolist()} N m, "
                    f"the robot has {robot.limits.effort.tolist()}")
        return ""

    def check(self, robot: RobotModel, payload_body: str, source: str = "") -> None:
        """Raise :class:`ModelFileError` unless this model fits (see :meth:`problem_with`)."""
        why = self.problem_with(robot, payload_body)
        if why:
            where = f"{source}: " if source else ""
            raise ModelFileError(f"{where}robot model refused: {why}")

    # ------------------------------------------------------------------ identification
    def normal_equations(self) -> NormalEquations:
        """The sums as the identification's state: one base row of iteration -1 (so that the
        runs of a new experiment, 0, 1, ..., follow it)."""
        row = np.concatenate([[-1, self.samples], self.atb, self.ata.ravel()])
        return NormalEquations(self.joint_names, self.payload_body, row[None, :])

    def identifier(self, robot: RobotModel) -> ParametricIdentifier:
        """A :class:`ParametricIdentifier` for ``robot`` holding this model's data."""
        self.check(robot, self.payload_body)
        ident = ParametricIdentifier(robot, self.payload_body, self.regularization)
        ident.restore(self.normal_equations())
        return ident

    def identified(self, robot: RobotModel) -> ParametricCorrection:
        """The identified parameters (the identification's solve of these sums)."""
        return self.identifier(robot).solve()

    def covariance(self) -> np.ndarray:
        """``(p, p)`` covariance of the parameters in the regressor's frame (payload in the
        payload joint's frame), see the module docstring."""
        if self.samples == 0:
            return np.zeros_like(self.ata)
        scale = float(np.mean(np.diag(self.ata))) or 1.0
        h = self.ata + (self.regularization + 1e-12) * scale * np.eye(self.ata.shape[0])
        s2 = float(np.mean((self.residual_std / self.effort_limits) ** 2))
        return s2 * np.linalg.inv(h)


def parameter_std(model: RobotModelFile, robot: RobotModel) -> np.ndarray:
    """Standard deviations in :meth:`ParametricCorrection.labels` order (payload in the
    body frame: the covariance mapped through the joint -> body frame change)."""
    cov = model.covariance()
    model.check(robot, model.payload_body)
    _, placement = payload_joint(robot.model, model.payload_body)
    t = np.array([transform_phi(e, placement.inverse()) for e in np.eye(10)]).T  # linear map
    m = np.eye(cov.shape[0])
    m[:10, :10] = t
    return np.sqrt(np.maximum(np.diag(m @ cov @ m.T), 0.0))


def torque_margin(model: RobotModelFile, robot: RobotModel, path: JointPath, k: float,
                  samples: int = 101) -> np.ndarray:
    """``(n,)`` N m: k standard deviations of the torque the model cannot predict on ``path``
    (module docstring). Raises ValueError for k < 0."""
    if not (np.isfinite(k) and k >= 0):
        raise ValueError(f"planner.model_margin must be a finite number of standard deviations"
                         f" >= 0, got {k}")
    if k == 0:
        return np.zeros(robot.dof)
    q = path.q(np.linspace(0.0, 1.0, samples))
    zero = np.zeros_like(q)
    y = model.identifier(robot).regressor(q, zero, zero)  # (K, n, p)
    param_var = np.einsum("knp,pr,knr->kn", y, model.covariance(), y).max(axis=0)
    return k * np.sqrt(model.residual_std ** 2 + np.maximum(param_var, 0.0))


# ---------------------------------------------------------------------- building and merging
def model_from_identification(robot: RobotModel, state: NormalEquations, regularization: float,
                              alpha: np.ndarray | None, scenario: str,
                              waypoints: np.ndarray, runs: int,
                              previous: RobotModelFile | None = None) -> RobotModelFile:
    """The model after an experiment: the identification's ``state`` (all its runs summed,
    including those of ``previous`` it started from), ``alpha`` ``(M, n)`` N m the final
    correction on this path (None: no residual measured), ``runs`` learned in it."""
    p = state.n_params
    blocks = state.blocks
    rows = int(blocks[:, 1].sum())
    atb = blocks[:, 2:2 + p].sum(axis=0)
    ata = blocks[:, 2 + p:].sum(axis=0).reshape(p, p)
    res = (np.zeros(robot.dof) if alpha is None
           else np.sqrt(np.mean(np.square(np.asarray(alpha, float)), axis=0)))
    prev_runs = previous.provenance.runs if previous else 0
    if previous is not None and prev_runs + runs > 0:  # pooled over the runs of every path
        res = np.sqrt((prev_runs * previous.residual_std ** 2 + runs * res ** 2)
                      / (prev_runs + runs))
    prov = previous.provenance if previous else Provenance()
    prov = Provenance(tuple(dict.fromkeys((*prov.scenarios, scenario))),
                      (*prov.paths, tuple(float(x) for x in np.ravel(waypoints))),
                      prev_runs + runs, now_utc(), prov.sources)
    return RobotModelFile(robot.name, robot.joint_names, state.payload_body,
                          robot.limits.effort.copy(), regularization, rows, atb, ata, res, prov)


def merge(models: list[RobotModelFile], sources: list[str] | None = None) -> RobotModelFile:
    """One model of several of the same robot: normal equations added (the information of
    every path), residual variances pooled by runs. Raises :class:`ModelFileError` when they
    are of different robots, joints, payload bodies, limits or regularization."""
    if not models:
        raise ModelFileError("no robot model to merge")
    first = models[0]
    for i, m in enumerate(models[1:], start=1):
        name = sources[i] if sources else f"model {i}"
        for attr in ("robot", "joint_names", "payload_body"):
            if getattr(m, attr) != getattr(first, attr):
                raise ModelFileError(f"{name}: {attr} {getattr(m, attr)!r} differs from "
                                     f"{getattr(first, attr)!r} of the first model")
        if not np.allclose(m.effort_limits, first.effort_limits, rtol=1e-9, atol=0):
            raise ModelFileError(f"{name}: torque limits differ from the first model's")
        if m.regularization != first.regularization:
            raise ModelFileError(f"{name}: regularization {m.regularization} differs from "
                                 f"{first.regularization} of the first model")
    if len(models) == 1:
        return first
    runs = sum(m.provenance.runs for m in models)
    res = (np.sqrt(sum(m.provenance.runs * m.residual_std ** 2 for m in models) / runs)
           if runs else np.zeros_like(first.residual_std))
    prov = Provenance(tuple(dict.fromkeys(s for m in models for s in m.provenance.scenarios)),
                      tuple(p for m in models for p in m.provenance.paths), runs, now_utc(),
                      tuple(sources or ()))
    return RobotModelFile(first.robot, first.joint_names, first.payload_body,
                          first.effort_limits, first.regularization,
                          sum(m.samples for m in models), sum(m.atb for m in models),
                          sum(m.ata for m in models), res, prov)


def now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


# ---------------------------------------------------------------------- YAML
def to_dict(model: RobotModelFile, robot: RobotModel | None = None) -> dict:
    """The file's content (``robot`` given: with the identified parameters and their std)."""
    out: dict = {"format": FORMAT, "robot": model.robot, "joint_names": list(model.joint_names),
                 "payload_body": model.payload_body,
                 "effort_limits": model.effort_limits.tolist(),
                 "regularization": model.regularization}
    if robot is not None:
        ident = model.identified(robot)
        out["identified"] = {"labels": ident.labels(), "values": ident.vector().tolist(),
                             "std": parameter_std(model, robot).tolist(),
                             "figures": ident.figures()}
    out["residual_std"] = model.residual_std.tolist()
    out["normal_equations"] = {"samples": int(model.samples), "atb": model.atb.tolist(),
                               "ata": model.ata.tolist()}
    pv = model.provenance
    out["provenance"] = {"scenarios": list(pv.scenarios), "paths": [list(p) for p in pv.paths],
                         "runs": pv.runs, "date": pv.date, "sources": list(pv.sources)}
    return out


def from_dict(data: object, source: str = "robot model") -> RobotModelFile:
    """Inverse of :func:`to_dict` (the identified values are recomputed, not read)."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ModelFileError(f"{source}: not a robot model file of format {FORMAT}")
    try:
        ne = data["normal_equations"]
        pv = data.get("provenance") or {}
        prov = Provenance(tuple(pv.get("scenarios", ())),
                          tuple(tuple(float(x) for x in p) for p in pv.get("paths", ())),
                          int(pv.get("runs", 0)), str(pv.get("date", "")),
                          tuple(pv.get("sources", ())))
        return RobotModelFile(str(data["robot"]), tuple(data["joint_names"]),
                              str(data["payload_body"]), np.asarray(data["effort_limits"], float),
                              float(data["regularization"]), int(ne["samples"]),
                              np.asarray(ne["atb"], float), np.asarray(ne["ata"], float),
                              np.asarray(data["residual_std"], float), prov)
    except (KeyError, TypeError) as e:
        raise ModelFileError(f"{source}: malformed robot model file ({e!r} missing or wrong)"
                             ) from None
    except ModelFileError as e:
        raise ModelFileError(f"{source}: {e}") from None


def save(model: RobotModelFile, path: Path, robot: RobotModel | None = None) -> Path:
    """Write ``path`` (a directory: ``path/robot_model.yaml``); returns the file."""
    path = Path(path)
    f = path / MODEL_FILE if path.is_dir() else path
    f.write_text(yaml.safe_dump(to_dict(model, robot), sort_keys=False, width=100))
    return f


def resolve(path: str | Path) -> Path:
    """The model file of ``path`` (a file, or a directory holding ``robot_model.yaml``)."""
    p = Path(path).expanduser()
    f = p / MODEL_FILE if p.is_dir() else p
    if not f.is_file():
        raise ModelFileError(f"{path}: no robot model file ({MODEL_FILE}) there")
    return f


def load(paths: str | Path | list[str | Path]) -> RobotModelFile:
    """Load one model file or directory, or several (merged, see :func:`merge`)."""
    items = [paths] if isinstance(paths, (str, Path)) else list(paths)
    files = [resolve(p) for p in items]
    models = [from_dict(yaml.safe_load(f.read_text()), str(f)) for f in files]
    return merge(models, [str(f) for f in files])


# ---------------------------------------------------------------------- an experiment's use
@dataclass(frozen=True)
class ModelStart:
    """What an experiment starting from a model file needs: the model, its normal equations
    for the learner's identification, the torque margin (N m per joint) for iteration 0."""

    model: RobotModelFile
    identification: NormalEquations
    margin: np.ndarray


def start_from(paths: list[str | Path], scenario) -> ModelStart:
    """Load (and merge) the model files ``paths`` for ``scenario``
    (:class:`ilc_experiment.scenario.Scenario`); raises :class:`ModelFileError` when they do
    not fit its robot or the scenario is not in hybrid mode."""
    return start_with(load(paths), scenario, ", ".join(str(p) for p in paths))


def start_with(model: RobotModelFile, scenario, source: str = "") -> ModelStart:
    """:class:`ModelStart` of ``model`` for ``scenario`` (see :func:`start_from`)."""
    from ilc_learner.learner_params import LEARNER_PARAMS, learner_mode
    from robot_path.params import get
    from topt_planner.planner_params import model_margin_sigmas

    if learner_mode(scenario.params) != "hybrid":
        raise ModelFileError("--model-from needs learner.mode hybrid (the identification "
                             "goes on from the model file)")
    body = str(get(scenario.params, {s.name: s for s in LEARNER_PARAMS}["learner.payload_body"]))
    model.check(scenario.robot, body, source)
    margin = torque_margin(model, scenario.robot, scenario.path,
                           model_margin_sigmas(scenario.params))
    return ModelStart(model, model.normal_equations(), margin)


def model_after(scenario, result, previous: RobotModelFile | None = None
                ) -> RobotModelFile | None:
    """The model after an offline hybrid experiment on ``scenario`` (``result``: its
    :class:`~ilc_experiment.learning_loop.OfflineResult`, started from ``previous`` or not);
    None when it identified nothing."""
    from ilc_learner.learner_params import LEARNER_PARAMS
    from robot_path.params import get

    state = result.identification
    if state is None or not result.runs:
        return None
    rho = float(get(scenario.params,
                    {s.name: s for s in LEARNER_PARAMS}["learner.id_regularization"]))
    last = result.runs[max(result.runs)]
    return model_from_identification(scenario.robot, state, rho, last.correction.alpha,
                                     scenario.name, scenario.path.waypoints, len(result.runs),
                                     previous)


def write_after(out: Path, scenario, result, start: ModelStart | None) -> Path | None:
    """Write ``out/robot_model.yaml`` after an offline hybrid experiment (:func:`model_after`);
    None when it identified nothing."""
    model = model_after(scenario, result, None if start is None else start.model)
    return None if model is None else save(model, Path(out) / MODEL_FILE, scenario.robot)
