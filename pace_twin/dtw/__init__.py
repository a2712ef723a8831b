"""pace_twin.dtw"""
