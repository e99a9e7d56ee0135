"""The user's own SMPL-X model file.

Import into the humanoid's body format, and skinning of exported parameters.
"""
