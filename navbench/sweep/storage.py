"""Result storage: one file per finished run (written atomically), consolidated into tables.

``DIR/.runs/<run_id>.npz`` holds a run's row, coverage curve and trajectory; it
appears only once complete (written to a temporary name, then renamed), so a
sweep killed at any moment resumes from exactly the runs that finished.
``runs.parquet``, ``coverage.parquet`` and ``trajectories.parquet`` are built
from those files with a fixed schema, also atomically.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from navbench.fileio import atomic_write
from navbench.metrics.coverage import THRESHOLDS
from navbench.sweep.runner import RunRecord

COVERAGE_COLUMNS = [f"t_cov_{int(round(t * 100))}" for t in THRESHOLDS]
RUNS_SCHEMA = pa.schema(
    [("run_id", pa.string()), ("algorithm", pa.string()), ("task", pa.string()), ("world", pa.string()),
     ("condition", pa.string()), ("world_seed", pa.int64()), ("world_hash", pa.string()), ("seed", pa.int64()),
     ("status", pa.string()), ("error", pa.string()), ("sim_time_s", pa.float64()), ("coverage", pa.float64()),
     ("redundancy", pa.float64()), ("path_length_m", pa.float64()), ("turning_rad", pa.float64()), ("collisions", pa.int64()),
     ("contact_time_s", pa.float64()), ("success", pa.bool_()), ("failed_flag", pa.bool_()),
     ("time_to_goal_s", pa.float64()), ("shortest_path_m", pa.float64()), ("path_ratio", pa.float64()),
     ("spl", pa.float64()), ("laps", pa.float64()), ("line_distance_m", pa.float64()),
     ("rejoin_fraction", pa.float64()), ("wall_score", pa.float64())]
    + [(c, pa.float64()) for c in COVERAGE_COLUMNS]
    + [("final_x", pa.float64()), ("final_y", pa.float64()), ("final_theta", pa.float64()),
       ("stack", pa.string()), ("run_wall_s", pa.float64()), ("batch_wall_s", pa.float64())]
)
COVERAGE_SCHEMA = pa.schema([("run_id", pa.string()), ("t", pa.float64()), ("coverage", pa.float64())])
TRAJECTORY_SCHEMA = pa.schema([("run_id", pa.string()), ("t", pa.float64()), ("x", pa.float64()),
                               ("y", pa.float64()), ("theta", pa.float64())])


class RunStore:
    """The per-run files of one output folder."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.parts = self.folder / ".runs"

    def ensure(self):
        self.parts.mkdir(parents=True, exist_ok=True)

    def save(self, record):
        buf = io.BytesIO()
        np.savez(buf, row=np.array(json.dumps(record.row)), coverage=record.coverage, trajectory=record.trajectory)
        data = buf.getvalue()
        atomic_write(self.parts / f"{record.row['run_id']}.npz", lambda tmp: Path(tmp).write_bytes(data))

    def load(self, run_id):
        with np.load(self.parts / f"{run_id}.npz") as z:
            return RunRecord(json.loads(str(z["row"])), z["coverage"], z["trajectory"])

    def finished(self):
        """{run_id: status} of every stored run."""
        out = {}
        if self.parts.is_dir():
            for p in self.parts.glob("*.npz"):
                try:
                    out[p.stem] = self.load(p.stem).row["status"]
                except Exception:  # an unreadable part counts as not done
                    continue
        return out


def runs_table(records):
    """The runs table (one row per run, sorted by run_id) with the fixed schema."""
    rows = sorted((r.row for r in records), key=lambda row: row["run_id"])
    cols = {f.name: [row.get(f.name) for row in rows] for f in RUNS_SCHEMA}
    return pa.Table.from_pydict(cols, schema=RUNS_SCHEMA)


def series_table(records, attr, schema):
    """Long table of a per-run time series (coverage or trajectory), sorted by run_id then t."""
    parts = []
    for rec in sorted(records, key=lambda r: r.row["run_id"]):
        arr = np.asarray(getattr(rec, attr), dtype=float).reshape(-1, len(schema) - 1)
        if len(arr):
            frame = pd.DataFrame(arr, columns=schema.names[1:])
            frame.insert(0, "run_id", rec.row["run_id"])
            parts.append(frame)
    frame = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame({n: [] for n in schema.names})
    return pa.Table.from_pandas(frame, schema=schema, preserve_index=False)


def write_tables(folder, records):
    """Write runs.parquet, coverage.parquet and trajectories.parquet atomically."""
    folder = Path(folder)
    for name, table in (("runs.parquet", runs_table(records)),
                        ("coverage.parquet", series_table(records, "coverage", COVERAGE_SCHEMA)),
                        ("trajectories.parquet", series_table(records, "trajectory", TRAJECTORY_SCHEMA))):
        atomic_write(folder / name, lambda tmp, t=table: pq.write_table(t, tmp))
