"""The humanoid.

SMPL-X skeleton vocabulary, actuation tables, neutral body, MJCF builder, qpos <-> SMPL-X.
"""
