"""Task quantities as pure functions.

Observation features, rewards, the phase heuristic, target trajectories.
"""
