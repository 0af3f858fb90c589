"""Verification: the bit-true model, vector files, target builds, fuzzing and benchmarks."""
