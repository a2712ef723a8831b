"""pace_twin.live: the estimators, the PACE policies and the twin on a real-time Xsens MVN stream."""
