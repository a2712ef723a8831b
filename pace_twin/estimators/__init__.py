"""pace_twin.estimators"""
