"""Re-running one stored run and checking that it reproduces its row exactly."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import pandas as pd

from navbench.metrics.coverage import COVERAGE_METRICS
from navbench.sweep.config import UNNAMED_PHYSICS, AlgorithmSpec, RunSpec, WorldSpec, run_identity
from navbench.sweep.runner import run_batch
from navbench.sweep.storage import measures_coverage


class ReplayError(ValueError):
    """A folder or run id that cannot be replayed; exit code 2."""


def _world_spec(entry, row, folder):
    kind = entry["kind"]
    if kind == "scenario":
        return WorldSpec("scenario", entry["label"], entry["scenario"])
    if kind == "random":
        return WorldSpec("random", entry["label"], "random", generator=entry["random"],
                         world_seeds=tuple(entry["world_seeds"]))
    path = Path(folder) / "worlds" / f"{row['world_hash']}.geojson"
    if not path.exists():
        raise ReplayError(f"{path}: the stored world of this run is missing")
    try:
        content = path.read_text(encoding="utf-8")
    except (OSError, ValueError) as exc:
        raise ReplayError(f"{path}: the stored world of this run is unreadable ({exc})") from None
    return WorldSpec("file", entry["label"], row["world"], content=content)


def rebuild_run(folder, run_id):
    """The RunSpec of a stored run, from the folder's manifest and runs table."""
    folder = Path(folder)
    try:
        manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
        runs = pd.read_parquet(folder / "runs.parquet")
    except (OSError, ValueError) as exc:
        reason = (str(exc).splitlines() or [""])[0]
        raise ReplayError(f"{folder}: not a finished sweep folder ({reason})") from None
    cfg = manifest.get("config") if isinstance(manifest, dict) else None
    if not isinstance(cfg, dict):
        raise ReplayError(f"{folder}: manifest.json is corrupt (no config)")
    if cfg.get("mode") == "grid":
        raise ReplayError(f"{folder}: a grid-mode sweep; replay re-runs engine runs only "
                          "(a grid sweep is deterministic: run it again to compare)")
    if "run_id" not in runs:
        raise ReplayError(f"{folder}: runs.parquet has no run_id column")
    match = runs[runs["run_id"] == run_id]
    if match.empty:
        raise ReplayError(f"{folder}: no run {run_id!r} in runs.parquet")
    row = match.iloc[0].to_dict()
    try:
        return _rebuild(folder, run_id, row, manifest, cfg)
    except (KeyError, TypeError, StopIteration) as exc:
        raise ReplayError(f"{folder}: manifest.json does not describe run {run_id} ({type(exc).__name__}: "
                          f"{exc})") from None


def _rebuild(folder, run_id, row, manifest, cfg):
    algorithm = next(a for a in cfg["algorithms"] if a["label"] == row["algorithm"])
    entry = next(w for w in cfg["worlds"] if w["label"] == row["condition"] and w.get("name", row["world"]) == row["world"])
    world = _world_spec(entry, row, folder)
    world_seed = None if row["world_seed"] is None or (isinstance(row["world_seed"], float)
                                                       and math.isnan(row["world_seed"])) else int(row["world_seed"])
    duration = min(cfg["duration"], cfg["quick"]["duration"]) if manifest.get("quick") else cfg["duration"]
    spec = AlgorithmSpec(algorithm["name"], algorithm["params"], algorithm["label"], algorithm.get("sensors", {}))
    run = RunSpec(run_id, spec, world, world_seed, int(row["seed"]), duration, cfg["dt"], cfg["task"],
                  cfg["goal_tolerance"], cfg["noise"], cfg["standoff"], {**cfg.get("sensors", {}), **spec.sensors},
                  cfg.get("physics", UNNAMED_PHYSICS))

    class _Cfg:  # the fields run_identity reads
        task, dt, goal_tolerance = cfg["task"], cfg["dt"], cfg["goal_tolerance"]
        noise, standoff, trajectory_hz = cfg["noise"], cfg["standoff"], cfg["outputs"]["trajectory_hz"]
        sensors = cfg.get("sensors", {})
        physics = cfg.get("physics", UNNAMED_PHYSICS)

    if world.kind == "file":  # GeoJSON files and maps replay from the stored GeoJSON of their world
        world_identity = {k: entry[k] for k in ("file_sha256", "map_sha256", "reader") if k in entry}
    else:
        world_identity = world.identity
    identity = run_identity(spec, world, world_seed, run.seed, duration, _Cfg)
    identity["world"] = world_identity
    if hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:16] != run_id:
        raise ReplayError(f"{folder}: run {run_id} cannot be rebuilt from the manifest (identity mismatch)")
    return run, row, cfg


def metrics_version(folder):
    """The metric version (:data:`navbench.metrics.METRICS_VERSION`) a sweep folder was computed with:
    its manifest's, 1 for folders from before versions were recorded."""
    try:
        manifest = json.loads((Path(folder) / "manifest.json").read_text())
    except (OSError, ValueError) as exc:
        raise ReplayError(f"{folder}: not a finished sweep folder ({exc})") from None
    provenance = manifest.get("provenance") if isinstance(manifest, dict) else None
    version = provenance.get("metrics_version", 1) if isinstance(provenance, dict) else 1
    if isinstance(version, bool) or not isinstance(version, int):
        raise ReplayError(f"{folder}: manifest.json is corrupt (metrics_version {version!r})")
    return version


def replay(folder, run_id):
    """Re-run a stored run: (run spec, record, differences {column: (stored, replayed)}), over the
    metrics the code measures for the run's task (a stored coverage number of a task that now measures
    none, from older code, is no difference)."""
    run, row, cfg = rebuild_run(folder, run_id)
    (record,) = run_batch([run], trajectory_hz=cfg["outputs"]["trajectory_hz"],
                          coverage_every=cfg["outputs"]["coverage_every"])
    unmeasured = () if measures_coverage(record.row) else COVERAGE_METRICS
    diffs = {}
    for key, stored in row.items():
        if key.endswith("_wall_s") or key == "traceback" or key in unmeasured:
            continue
        new = record.row.get(key)
        if not _same(stored, new):
            diffs[key] = (stored, new)
    return run, record, diffs


def _same(a, b):
    missing = lambda v: v is None or (isinstance(v, float) and math.isnan(v))
    if missing(a) or missing(b):
        return missing(a) and missing(b)
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b)
    return a == b


def rounding_only(diffs, tolerance=1e-9):
    """The largest relative difference of :func:`replay`'s ``diffs`` {column: (stored, replayed)} if every
    one is a float within ``tolerance`` of its stored value (the same run, rounded otherwise), else None."""
    worst = 0.0
    for old, new in diffs.values():
        if not all(isinstance(v, float) and math.isfinite(v) for v in (old, new)):
            return None
        worst = max(worst, abs(new - old) / max(abs(old), abs(new)))
    return worst if worst <= tolerance else None
