"""pace_twin.render"""
