"""Stage 1, numerics: the integrators of one controller sample and the one explicit Runge-Kutta helper.
"""
