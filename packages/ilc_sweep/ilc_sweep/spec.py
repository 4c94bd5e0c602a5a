"""A study as data: the sweep spec (YAML) and the cases it expands to (pure Python, no Ray).

::

    sweep:
      name: transfer_study          # names the table's rows
      seed: 0                       # every random path and learning path derives from it
      scenarios: [planar2_payload]  # shipped names or files
      iterations: 4                 # runs per case
      paths:                        # path families, each expanded per scenario
        - scenario                  # the scenario's own path
        - random: {count: 5, waypoints: 4, spread: 0.6}
        - waypoints: [[-1.0, 0.2], [0.0, -0.5], [1.0, 0.3]]   # rad, one list per waypoint
      modes: [alpha, hybrid, transfer]
      transfer: {learn_paths: 3, learn_iterations: 3, model_margin: 1.0}
                                    # or {model_from: [runs/a, runs/b], model_margin: 1.0}
      variants:                     # parameter sets (objectives, sensing ...); default: one
        - {name: base, params: {}}
        - {name: paper, params: {learner.objective: paper}}

**Random paths** (``random``): ``waypoints`` points drawn uniformly, per joint, within
``spread`` rad of the scenario path's mean pose and inside the position limits (5 % of the
range kept off each limit), from a generator seeded by (sweep seed, scenario, family index,
path index): the same spec gives the same paths. A draw whose spline through the points leaves
the position limits between them is drawn again (from the same generator).

**Modes**: ``alpha`` (``learner.mode: alpha``), ``hybrid`` (identification + alpha from the
nominal model), ``transfer`` (hybrid, starting from a robot model file learned in the same
case on ``learn_paths`` other random paths of the same family parameters, ``learn_iterations``
runs each, or from the given files ``model_from`` (relative to the spec's folder, merged), and
planning iteration 0 with ``planner.model_margin`` = ``model_margin``).

Every case has an id that hashes what it runs (scenario, waypoints, mode, variant, iterations,
transfer settings): a rerun recognises the cases done.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

MODES = ("alpha", "hybrid", "transfer")
#: Position-limit range fraction random waypoints keep off each limit.
LIMIT_MARGIN = 0.05


class SpecError(ValueError):
    """The sweep spec is malformed (names the key)."""


@dataclass(frozen=True)
class Transfer:
    """The transfer mode's learning: ``learn_paths`` random paths, ``learn_iterations`` runs
    each, then iteration 0 with ``model_margin`` standard deviations (``planner.model_margin``)."""

    learn_paths: int = 3
    learn_iterations: int = 3
    model_margin: float = 0.0
    #: robot model files (absolute) used instead of learning, and the SHA-256 of their content
    model_from: tuple[str, ...] = ()
    model_digest: str = ""


@dataclass(frozen=True)
class Case:
    """One offline experiment of the sweep.

    Attributes:
        scenario: scenario name or file; variant: name of the parameter set, params: its
        parameter overrides; path_id: ``<family>:<index>``; path_seed: the seed the path was
        drawn with (-1: given); waypoints: ``(K, n)`` rad as nested lists; mode: see
        :data:`MODES`; iterations: runs; transfer: the transfer settings (transfer mode);
        learn_paths: waypoints of the transfer mode's learning paths.
    """

    scenario: str
    variant: str
    params: dict[str, Any]
    path_id: str
    path_seed: int
    waypoints: list[list[float]]
    mode: str
    iterations: int
    transfer: Transfer | None = None
    learn_paths: list[list[list[float]]] = field(default_factory=list)

    @property
    def case_id(self) -> str:
        """Stable id of what the case runs (16 hex digits)."""
        key = json.dumps({k: v for k, v in asdict(self).items() if k != "path_id"},
                         sort_keys=True, default=str)
        return hashlib.sha256(key.encode()).hexdigest()[:16]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Case:
        d = dict(d)
        t = d.get("transfer")
        d["transfer"] = None if t is None else Transfer(**{
            **t, "model_from": tuple(t.get("model_from", ()))})
        return cls(**d)


@dataclass(frozen=True)
class SweepSpec:
    name: str
    seed: int
    scenarios: tuple[str, ...]
    iterations: int
    paths: tuple[Any, ...]
    modes: tuple[str, ...]
    transfer: Transfer
    variants: tuple[tuple[str, dict[str, Any]], ...]
    raw: dict[str, Any]


def _require(cond: bool, msg: str) -> None:
    if not cond:
        raise SpecError(msg)


def parse_spec(data: Any, source: str = "spec", base: Path | None = None) -> SweepSpec:
    """:class:`SweepSpec` of the YAML content ``data`` (``base``: the folder relative paths
    start from; default the current one); raises :class:`SpecError`."""
    _require(isinstance(data, dict) and isinstance(data.get("sweep"), dict),
             f"{source}: needs a top-level 'sweep:' mapping")
    s = data["sweep"]
    known = {"name", "seed", "scenarios", "iterations", "paths", "modes", "transfer", "variants"}
    unknown = sorted(set(s) - known)
    _require(not unknown, f"{source}: unknown key(s) sweep.{', sweep.'.join(unknown)} (known: "
                          f"{', '.join(sorted(known))})")
    scenarios = s.get("scenarios")
    _require(isinstance(scenarios, list) and scenarios and all(isinstance(x, str)
                                                               for x in scenarios),
             f"{source}: sweep.scenarios must be a non-empty list of scenario names or files")
    iterations = s.get("iterations", 4)
    _require(isinstance(iterations, int) and iterations >= 1,
             f"{source}: sweep.iterations must be an integer >= 1, got {iterations!r}")
    modes = s.get("modes", ["hybrid"])
    _require(isinstance(modes, list) and modes and all(m in MODES for m in modes),
             f"{source}: sweep.modes must be a list of {list(MODES)}, got {modes!r}")
    paths = s.get("paths", ["scenario"])
    _require(isinstance(paths, list) and paths, f"{source}: sweep.paths must be a list")
    for i, fam in enumerate(paths):
        ok = fam == "scenario" or (isinstance(fam, dict) and len(fam) == 1
                                   and next(iter(fam)) in ("random", "waypoints"))
        _require(ok, f"{source}: sweep.paths[{i}] must be 'scenario', {{random: {{...}}}} or "
                     f"{{waypoints: [[...], ...]}}, got {fam!r}")
    t = s.get("transfer") or {}
    _require(isinstance(t, dict) and set(t) <= {"learn_paths", "learn_iterations",
                                                 "model_margin", "model_from"},
             f"{source}: sweep.transfer takes learn_paths, learn_iterations, model_margin, "
             "model_from")
    files = t.get("model_from") or []
    _require(isinstance(files, list) and all(isinstance(f, str) for f in files),
             f"{source}: sweep.transfer.model_from must be a list of robot model files or "
             "experiment folders")
    model_from, digest = model_files(files, base or Path.cwd(), source)
    transfer = Transfer(int(t.get("learn_paths", 3)), int(t.get("learn_iterations", 3)),
                        float(t.get("model_margin", 0.0)), model_from, digest)
    _require(transfer.learn_paths >= 1 and transfer.learn_iterations >= 1
             and transfer.model_margin >= 0,
             f"{source}: sweep.transfer needs learn_paths, learn_iterations >= 1 and "
             "model_margin >= 0")
    variants_raw = s.get("variants") or [{"name": "base", "params": {}}]
    variants = []
    for i, v in enumerate(variants_raw):
        _require(isinstance(v, dict) and isinstance(v.get("name"), str)
                 and isinstance(v.get("params", {}), dict),
                 f"{source}: sweep.variants[{i}] must be {{name: str, params: {{...}}}}")
        variants.append((v["name"], dict(v.get("params") or {})))
    names = [v[0] for v in variants]
    _require(len(set(names)) == len(names), f"{source}: variant names repeat: {names}")
    seed = s.get("seed", 0)
    _require(isinstance(seed, int), f"{source}: sweep.seed must be an integer")
    return SweepSpec(str(s.get("name", Path(source).stem)), seed, tuple(scenarios), iterations,
                     tuple(paths), tuple(modes), transfer, tuple(variants), data)


def model_files(files: list[str], base: Path, source: str) -> tuple[tuple[str, ...], str]:
    """(absolute model files, SHA-256 of their contents) of ``files`` (files or folders)."""
    from ilc_experiment.robot_model_file import ModelFileError, resolve

    out, h = [], hashlib.sha256()
    for f in files:
        p = Path(f).expanduser()
        try:
            r = resolve(p if p.is_absolute() else base / p)
        except ModelFileError as e:
            raise SpecError(f"{source}: sweep.transfer.model_from: {e}") from None
        out.append(str(r.resolve()))
        h.update(r.read_bytes())
    return tuple(out), (h.hexdigest() if files else "")


def load_spec(path: str | Path) -> SweepSpec:
    p = Path(path)
    return parse_spec(yaml.safe_load(p.read_text()), str(p), p.resolve().parent)


#: Draws of a random path before giving up on one that stays within the position limits.
MAX_DRAWS = 100


def random_waypoints(center: np.ndarray, lower: np.ndarray, upper: np.ndarray, count: int,
                     spread: float, rng: np.random.Generator) -> np.ndarray:
    """``(count, n)`` rad: uniform within ``spread`` of ``center`` per joint, inside the
    position limits less :data:`LIMIT_MARGIN` of their range, the spline through them inside
    the limits (redrawn otherwise); raises :class:`SpecError` after :data:`MAX_DRAWS`."""
    from robot_path.path import JointPath

    span = upper - lower
    lo = np.maximum(center - spread, lower + LIMIT_MARGIN * span)
    hi = np.minimum(center + spread, upper - LIMIT_MARGIN * span)
    hi = np.maximum(hi, lo)
    s = np.linspace(0.0, 1.0, 2001)
    for _ in range(MAX_DRAWS):
        wp = lo + (hi - lo) * rng.random((count, center.size))
        q = JointPath(wp).q(s)
        if (q >= lower).all() and (q <= upper).all():
            return wp
    raise SpecError(f"no random path of {count} waypoints within {spread} rad of the mean pose "
                    f"stays inside the position limits after {MAX_DRAWS} draws")


def path_rng(seed: int, scenario: str, family: int, index: int, role: str = "case"
             ) -> tuple[np.random.Generator, int]:
    """The generator of one random path and the integer seed it was made from."""
    h = hashlib.sha256(f"{seed}|{scenario}|{family}|{index}|{role}".encode()).digest()
    s = int.from_bytes(h[:4], "little")
    return np.random.default_rng(s), s


def family_paths(fam: Any, family: int, scenario_waypoints: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, seed: int, scenario: str, role: str = "case",
                 count: int | None = None) -> list[tuple[str, int, np.ndarray]]:
    """(path_id, path_seed, waypoints) of path family ``fam`` (see the module docstring)."""
    n = scenario_waypoints.shape[1]
    if fam == "scenario":
        return [(f"scenario:{family}", -1, scenario_waypoints)]
    kind, body = next(iter(fam.items()))
    if kind == "waypoints":
        wp = np.asarray(body, float)
        if wp.ndim != 2 or wp.shape[1] != n or wp.shape[0] < 2:
            raise SpecError(f"sweep.paths[{family}].waypoints must be >= 2 lists of {n} "
                            f"joint positions (rad), got shape {wp.shape}")
        return [(f"waypoints:{family}", -1, wp)]
    body = body or {}
    if not isinstance(body, dict) or not set(body) <= {"count", "waypoints", "spread"}:
        raise SpecError(f"sweep.paths[{family}].random takes count, waypoints, spread")
    k = int(body.get("count", 1)) if count is None else count
    m = int(body.get("waypoints", 4))
    spread = float(body.get("spread", 0.6))
    if k < 1 or m < 2 or not spread > 0:
        raise SpecError(f"sweep.paths[{family}].random needs count >= 1, waypoints >= 2, "
                        f"spread > 0 rad")
    center = scenario_waypoints.mean(axis=0)
    out = []
    for i in range(k):
        rng, s = path_rng(seed, scenario, family, i, role)
        out.append((f"random:{family}:{role}:{i}" if role != "case" else f"random:{family}:{i}",
                    s, random_waypoints(center, lower, upper, m, spread, rng)))
    return out


def expand(spec: SweepSpec) -> list[Case]:
    """Every case of ``spec``: scenarios x variants x path families x modes, in that order."""
    from ilc_experiment.scenario import load_scenario

    cases = []
    for scen in spec.scenarios:
        sc = load_scenario(scen)
        lim = sc.robot.limits
        wp0 = np.asarray(sc.path.waypoints, float)
        for vname, vparams in spec.variants:
            for f, fam in enumerate(spec.paths):
                for path_id, pseed, wp in family_paths(fam, f, wp0, lim.lower, lim.upper,
                                                       spec.seed, scen):
                    for mode in spec.modes:
                        learn: list = []
                        transfer = None
                        if mode == "transfer":
                            transfer = spec.transfer
                        if mode == "transfer" and not transfer.model_from:
                            lfam = fam if isinstance(fam, dict) and "random" in fam else {
                                "random": {}}
                            learn = [w.tolist() for _, _, w in family_paths(
                                lfam, f, wp0, lim.lower, lim.upper, spec.seed, scen,
                                role="learn", count=transfer.learn_paths)]
                        cases.append(Case(scen, vname, vparams, path_id, pseed, wp.tolist(),
                                          mode, spec.iterations, transfer, learn))
    return cases
