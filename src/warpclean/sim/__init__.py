"""The simulated character: its collision shapes as the kernels take them (`shapes`, NumPy and Warp only) and its
asset loaded into a Newton ModelBuilder (`character_model`, which imports Newton)."""
