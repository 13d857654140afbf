"""DeepMimic's end-effector term, relaxed like the position term: hands and feet where the reference has them,
relative to the root.

Why root-relative: the artifacts warpclean cleans move the reference root (a +5 cm float, a low-passed root
height) and with it every body's world position, so a world-space foot target would ask the simulated foot to hover
above the ground where the capture floats. The limb's pose relative to the root is what those artifacts leave
intact; it is also what the mean-over-bodies position term barely sees: a swing foot lifted 1.5 cm where the
reference lifts it 8 cm costs that term 0.3% (one body of fifteen: exp(-10 * 0.065^2 / 15) = 0.997), so without this
term the simulated step turns into a shuffle that skims the ground.

Agent-major arrays [A, B] and reference rows [M * F, B] as in `tracking.py`; body 0 is the root. Relaxation as the
position term's: e_j = max(|(p_j - p_0) - (p^_j - p^_0)| - kappa rho_t, 0).
"""

import warp as wp

from .tracking import ref_row


@wp.kernel(enable_backward=False)
def end_effector_reward(
    body_pos_w: wp.array2d[wp.vec3],
    ref_body_pos_w: wp.array2d[wp.vec3],
    ref_index: wp.array[wp.int32],
    frame: wp.array[wp.int32],
    rho: wp.array[float],
    effector_body: wp.array[wp.int32],
    kappa: float,
    num_frames: int,
    w_end: float,
    k_end: float,
    # outputs
    reward: wp.array[float],
    term: wp.array[float],
):
    """term[a] = exp(-k_end sum_e e_e^2) (1/m^2) over the effector bodies; reward[a] += w_end term[a]."""
    a = wp.tid()
    row = ref_row(ref_index[a], frame[a], num_frames)
    slack = kappa * rho[row]
    root = body_pos_w[a, 0]
    ref_root = ref_body_pos_w[row, 0]
    err = float(0.0)
    for e in range(effector_body.shape[0]):
        b = effector_body[e]
        d = wp.max(wp.length((body_pos_w[a, b] - root) - (ref_body_pos_w[row, b] - ref_root)) - slack, 0.0)
        err += d * d
    t = wp.exp(-k_end * err)
    term[a] = t
    reward[a] = reward[a] + w_end * t
