"""Demonstrations: synthetic Xsens-like right-hand trajectories grounded in the workcell, real-format
import (Xsens MVNX, CSV, NPZ), dataset directories, and Gaussian duration fits.

    >>> from pace_twin.data import builtin_dataset
    >>> ds = builtin_dataset()
    >>> ref = ds.reference("rail_placing")          # Trajectory: positions (m, 3) m, dt 0.1 s
    >>> len(ds.split("rail_placing", "training"))   # train (15) + validation (5)
    20
"""

from pace_twin.data.anthropometry import Body
from pace_twin.data.durations import fit_human_durations
from pace_twin.data.io import (
    IMPORT_LIMITS,
    TIME_UNITS,
    UNITS,
    ImportLimits,
    builtin_dataset,
    import_files,
    load_dataset,
    read_csv,
    read_npz,
    read_trajectory,
    resample,
    save_dataset,
    write_csv,
    write_npz,
)
from pace_twin.data.mvnx import read_mvnx, write_mvnx
from pace_twin.data.sensor import XSENS_MVN, SensorModel
from pace_twin.data.synthetic import (
    DEFAULT_SEED,
    GENERATOR_VERSION,
    GeneratorConfig,
    SubjectStyle,
    generate_dataset,
    generate_trajectory,
)
from pace_twin.data.trajectory import MIN_SAMPLES, REPLAY_SPLITS, SPLITS, STORED_SPLITS, Dataset, Trajectory, min_jerk

__all__ = [
    "Trajectory",
    "Dataset",
    "SPLITS",
    "STORED_SPLITS",
    "REPLAY_SPLITS",
    "min_jerk",
    "MIN_SAMPLES",
    "builtin_dataset",
    "load_dataset",
    "save_dataset",
    "import_files",
    "generate_dataset",
    "generate_trajectory",
    "GeneratorConfig",
    "SubjectStyle",
    "Body",
    "SensorModel",
    "XSENS_MVN",
    "DEFAULT_SEED",
    "GENERATOR_VERSION",
    "read_trajectory",
    "read_csv",
    "write_csv",
    "read_npz",
    "write_npz",
    "read_mvnx",
    "write_mvnx",
    "resample",
    "UNITS",
    "TIME_UNITS",
    "ImportLimits",
    "IMPORT_LIMITS",
    "fit_human_durations",
]
