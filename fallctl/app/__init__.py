"""The application: CLI, simulate, inspect, compare, reports, plots and metrics.

Nothing in fallctl imports this package.
"""
