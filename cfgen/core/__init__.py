"""Stage 0, core: what every stage shares (errors, numbers, text rules, registries, SIGINT, writing a
folder, the template environment, the C compiler). Imports nothing of cfgen above it.
"""
