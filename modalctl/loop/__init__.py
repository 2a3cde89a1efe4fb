"""Loop layer: plants and closed loops, dense (control.StateSpace) and modal
(ModalClosedLoop). Uses design, model and base.
"""
