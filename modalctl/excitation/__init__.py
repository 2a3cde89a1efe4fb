"""Excitation: synthetic ground motions and record readers. Uses the base
layer only.
"""
