"""Stage 5, oracle: the independent NumPy reference of the controller and its closed-loop simulations,
written from the equations, never from the design stage (the agreement of the two is what the tests prove).
"""
