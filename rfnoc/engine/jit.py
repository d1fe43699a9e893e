"""The compilation settings of the engine's kernels."""

from numba import njit

# cache: compiled once, kept on disk; error_model numpy: x / 0 gives inf or nan as in numpy, never an
# exception; no fastmath, so no reordering or FMA contraction: the numpy engine's numbers to the bit.
jit = njit(cache=True, error_model="numpy")
