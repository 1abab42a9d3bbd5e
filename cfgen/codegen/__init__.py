"""Stage 6, codegen: the sampled-data step (the zero-order hold), the kernels printed as C, and the
rendered files of a generated folder.
"""
