"""The user's own SMPL-X model: import into the humanoid's body format, skinning of exported
parameters.
"""
