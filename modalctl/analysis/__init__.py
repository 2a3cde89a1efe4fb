"""Analysis layer: simulation, spillover, frequency-domain tables and norms,
plots. Uses loop, design, model, excitation and base.
"""
