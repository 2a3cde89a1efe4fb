"""Model layer: structures (M, C, K, D), damping specifications, modal analysis
and its eigensolvers, mass identification. Uses the base layer only.
"""
