"""pace-twin: a MuJoCo digital-twin benchmark for real-time human progress estimation and proactive
robot assistance (OS-DTW progress estimation, completion-time prediction, PACE assistance policies)."""

__version__ = "0.1.0"

__all__ = ["__version__"]

# Registers the Gymnasium ids (entry-point strings only: no environment, estimator or MuJoCo import).
import pace_twin.envs  # noqa: E402, F401
