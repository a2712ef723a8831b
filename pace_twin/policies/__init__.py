"""pace_twin.policies"""
