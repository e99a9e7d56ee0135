"""The humanoid and its assets: SMPL-X skeleton, neutral body, MJCF builder, objects, scene."""
