"""The compilation settings of the engine's kernels."""

from numba import njit

# cache: compiled once, kept on disk; error_model numpy: x / 0 gives inf or nan as in numpy, never an
# exception; no fastmath, so no reordering or FMA contraction: the numpy engine's numbers to the bit.
jit = njit(cache=True, error_model="numpy")
# A step that allocates nothing (nor calls what does) borrows its arrays without reference counting.
# Each count is an atomic operation, and numba cannot prune those across the calls and loops of the
# closed loop: with every step counting, they took 28 % of an EKF run.
step = njit(cache=True, error_model="numpy", _nrt=False)  # type: ignore[call-overload]  # numba's private flag
# IR-inlined into its callers, where a profile shows the gain: the normal draws (a call each
# otherwise, 8 % of an EKF run) and the wheel noise (11 % of a particle filter's, one call per particle).
inlined_step = njit(cache=True, error_model="numpy", _nrt=False, inline="always")  # type: ignore[call-overload]
# IR-inlined, allocating: a model's per-run state, so that its arrays are the loop's own (LLVM then
# knows they alias nothing, and keeps them in registers: the radio's loop 15 % faster than with
# them passed in)
inlined = njit(cache=True, error_model="numpy", inline="always")
