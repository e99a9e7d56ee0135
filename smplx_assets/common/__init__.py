"""Helpers of every layer: atomic writes, cache folders (:mod:`.io`), the CLI parser (:mod:`.cli`).

They live in the bottom package so that the assets use them without importing the
environments; :mod:`hoi_envs.util.io` and :mod:`hoi_envs.util.cli` hand them on.
"""
