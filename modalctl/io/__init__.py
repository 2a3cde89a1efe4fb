"""I/O: saved designs, design files, safe report folders. Uses model, design,
loop, excitation and base.
"""
