"""pace_twin.twin"""
