"""Stage 9, tune: `cfgen tune`, the parametric closed loop and its search.
"""
