"""pace-twin: a MuJoCo digital-twin benchmark for real-time human progress estimation and proactive
robot assistance (OS-DTW progress estimation, completion-time prediction, PACE assistance policies)."""

__version__ = "0.1.0"

__all__ = ["__version__"]
