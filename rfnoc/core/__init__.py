"""rfnoc's numerical core: numpy and scipy only, no I/O, no global state."""

# The layout of the random streams (rfnoc.core.noise); recorded in every log and sweep, and said by
# `rfnoc --version` (so it lives here, where reading it imports no numpy). 1: 2 + S normals per
# sample, in blocks.
STREAM_VERSION = 2
