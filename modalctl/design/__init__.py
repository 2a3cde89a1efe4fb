"""Design layer: per-mode LQR (closed forms and control.lqr), the modal
controller and its allocation, IMSC and MIMSC. Uses the model and base layers.
"""
