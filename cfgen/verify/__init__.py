"""Stage 7, verify: a generated folder compiled and checked (binding, harness, check, verify, proof, FMU, MISRA).
"""
