"""pace_twin.bench"""
