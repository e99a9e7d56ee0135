"""Shared helpers: rotations, headless rendering, atomic writes and cache folders."""
