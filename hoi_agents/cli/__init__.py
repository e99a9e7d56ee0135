"""Command-line programs (``python -m hoi_agents.<name>``): train, evaluate, render, report, plots,
showcase.
"""
