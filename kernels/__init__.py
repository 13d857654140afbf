"""warpclean's Warp kernels, one module per concern.

Conventions for every kernel: Z up, metres, quaternions x y z w, signed distance negative = penetration.
"""
