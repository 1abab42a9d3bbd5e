"""Stage 3, plan: the spec resolved once into the facts the later stages read (design options, the
reference input, the controller state's layout), so that each is decided in one place.
"""
