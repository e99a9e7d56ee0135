"""Task quantities as pure functions: observation features, rewards, phase heuristic, target
trajectories.
"""
