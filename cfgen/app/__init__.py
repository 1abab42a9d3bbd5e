"""Stage 11, app: the command line, its figures and the shipped examples.
"""
