"""Base layer: exceptions and warnings, the configuration registry, signal names,
argument validation and the lock around python-control's solvers. Imports nothing of
modalctl.
"""
