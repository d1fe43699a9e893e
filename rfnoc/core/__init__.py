"""rfnoc's numerical core: numpy and scipy only, no I/O, no global state."""
