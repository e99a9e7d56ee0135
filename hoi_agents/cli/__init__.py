"""Command-line programs, run as ``python -m hoi_agents.<name>``.

train, evaluate, render, report, plots, synthesize.
"""
