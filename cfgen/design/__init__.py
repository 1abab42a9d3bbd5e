"""Stage 4, design: the validated model (CasADi SX) and the symbolic controller, by design option.
"""
