"""pace_twin.envs"""
