"""pace_twin.data"""
