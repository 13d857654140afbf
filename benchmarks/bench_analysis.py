"""Benchmark of the analysis kernels: frames/s and capsule-pair tests/s for N frames x 1, 2, 4, 8 characters.

Beside Warp: a torch-vectorised version of the same maths (shape segments in world, segment distance with the same
clamping as `kernels/penetration.py`, per-frame max and argmax per pair group) on the same device, fed the same body
poses; the script checks both give the same rho_t.

    PYTHONPATH=src python benchmarks/bench_analysis.py [--device cpu|cuda:0] [--frames 10000] [--chars 1,2,4,8]
                                                      [--out benchmarks/results/analysis_<dev>.json]

Timed (best of --repeats, after one warm-up run that compiles): "analyze" = all of `analyze()` (FK, penetration,
ground, feet, jitter kernels, copies back, stances and summary); "penetration" = the penetration stage alone
(shape segments + pair depths + per-frame reduction, poses already on device), for Warp's two launch layouts
(fused: frame x group looping over pairs; pairs: frame x pair, then reduce) and for torch.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))

import torch  # noqa: E402
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING  # Warp 1.19: `quiet` no longer silences the banner and module loads

from warpclean import HUMANOID, quat  # noqa: E402
from warpclean.analysis import artifacts as art  # noqa: E402
from warpclean.clip import CharacterMotion, Clip  # noqa: E402


def make_clip(frames: int, chars: int, seed: int = 123) -> Clip:
    """Characters in a row 0.9 m apart doing random, smooth-ish joint motion: some self and inter contact."""
    rng = np.random.default_rng(seed)
    nb = HUMANOID.body_count
    motions = []
    for c in range(chars):
        phase = rng.uniform(0, 2 * np.pi, (1, nb, 3))
        amp = rng.uniform(0.2, 0.9, (1, nb, 3))
        t = np.arange(frames)[:, None, None] / 30.0
        joint = quat.from_rotvec(amp * np.sin(2 * np.pi * 0.4 * t + phase))
        root = np.zeros((frames, 3))
        root[:, 1] = 0.9 * c
        root[:, 2] = 0.9 + 0.03 * np.sin(np.arange(frames) / 10.0)
        yaw = quat.from_axis_angle([0.0, 0.0, 1.0], 0.3 * np.sin(np.arange(frames) / 25.0 + c))
        motions.append(CharacterMotion(f"c{c}", root, yaw, joint))
    return Clip(30.0, motions, name=f"bench_{chars}")


def sync(device):
    wp.synchronize_device(device)
    if str(device).startswith("cuda"):
        torch.cuda.synchronize()


def best_time(fn, device, repeats: int) -> float:
    fn()  # warm-up: compiles kernels, allocates
    sync(device)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        sync(device)
        best = min(best, time.perf_counter() - t0)
    return best


class TorchPenetration:
    """The penetration maths in torch (float32), from flattened body poses [sum_c T * B, 3/4] on `device`."""

    def __init__(self, shapes: art.ShapeTable, pairs: art.PairList, char_bodies: list[int], frames: int, device):
        dev = torch.device(str(device))
        self.device = dev
        base = np.concatenate([[0], np.cumsum(np.asarray(char_bodies) * frames)[:-1]])
        # pose index of shape s at frame t: base[char] + t * bodies[char] + body
        self.shape_base = torch.as_tensor(base[shapes.char] + shapes.body, device=dev)
        self.shape_stride = torch.as_tensor(np.asarray(char_bodies)[shapes.char], device=dev)
        self.p0 = torch.as_tensor(shapes.p0_b, dtype=torch.float32, device=dev)
        self.p1 = torch.as_tensor(shapes.p1_b, dtype=torch.float32, device=dev)
        self.radius = torch.as_tensor(shapes.radius, dtype=torch.float32, device=dev)
        self.a = torch.as_tensor(pairs.a.astype(np.int64), device=dev)
        self.b = torch.as_tensor(pairs.b.astype(np.int64), device=dev)
        self.groups = [(int(s), int(e)) for s, e in zip(pairs.group_start[:-1], pairs.group_start[1:])]
        self.frames = frames

    @staticmethod
    def rotate(q, v):
        u, w = q[..., :3], q[..., 3:]
        t = 2.0 * torch.cross(u, v, dim=-1)
        return v + w * t + torch.cross(u, t, dim=-1)

    @staticmethod
    def segment_distance(a0, a1, b0, b1, eps=1e-12, par=1e-12):
        d1, d2, r = a1 - a0, b1 - b0, a0 - b0
        dot = lambda x, y: (x * y).sum(-1)  # noqa: E731
        a, e, f, c, b = dot(d1, d1), dot(d2, d2), dot(d2, r), dot(d1, r), dot(d1, d2)
        pa, pb = a <= eps, e <= eps
        sa, se = torch.where(pa, 1.0, a), torch.where(pb, 1.0, e)
        n = torch.cross(d1, d2, dim=-1)
        nn = dot(n, n)
        s = torch.where(nn > par * a * e, (dot(torch.cross(-r, d2, dim=-1), n) / torch.where(nn > 0, nn, 1.0))
                        .clamp(0, 1), torch.zeros_like(a))
        t = (b * s + f) / se
        s = torch.where(t < 0, (-c / sa).clamp(0, 1), torch.where(t > 1, ((b - c) / sa).clamp(0, 1), s))
        t = t.clamp(0, 1)
        # a point vs a segment, a segment vs a point, two points
        s = torch.where(pa, torch.zeros_like(s), torch.where(pb, (-c / sa).clamp(0, 1), s))
        t = torch.where(pa & ~pb, (f / se).clamp(0, 1), torch.where(pb, torch.zeros_like(t), t))
        return torch.linalg.norm(r + d1 * s[..., None] - d2 * t[..., None], dim=-1)

    def __call__(self, pos, rot, chunk: int = 1000):
        """Max depth [T, G] and worst pair [T, G] (-1 where nothing touches)."""
        out_d, out_i = [], []
        for t0 in range(0, self.frames, chunk):
            t = torch.arange(t0, min(t0 + chunk, self.frames), device=self.device)
            idx = self.shape_base[None] + t[:, None] * self.shape_stride[None]  # [t, S]
            p, q = pos[idx], rot[idx]
            s0 = p + self.rotate(q, self.p0.expand_as(p))
            s1 = p + self.rotate(q, self.p1.expand_as(p))
            depth = (self.radius[self.a] + self.radius[self.b]
                     - self.segment_distance(s0[:, self.a], s1[:, self.a], s0[:, self.b], s1[:, self.b])).clamp_min(0)
            ds, ids = [], []
            for s, e in self.groups:
                m, i = depth[:, s:e].max(dim=1)
                ds.append(m)
                ids.append(torch.where(m > 0, i + s, -1))
            out_d.append(torch.stack(ds, 1))
            out_i.append(torch.stack(ids, 1))
        return torch.cat(out_d), torch.cat(out_i)


def bench(frames: int, chars: int, device, repeats: int) -> dict:
    clip = make_clip(frames, chars)
    names = [(m.name, m.character) for m in clip.characters]
    shapes = art.build_shape_table(names)
    pairs = art.build_pairs(names, device=device)
    char_bodies = [ch.body_count for _, ch in names]
    dev = art.DeviceShapes(shapes, char_bodies, frames, device)
    pos, rot = art.device_poses(clip, device)
    tests = frames * pairs.count

    def warp_pen(mode):
        seg0, seg1 = art.shape_segments(dev, pos, rot, frames, device)
        return art.penetration_per_frame(seg0, seg1, dev.radius, pairs, frames, mode, device)

    row = {"characters": chars, "frames": frames, "pairs": pairs.count,
           "self_pairs_per_character": int(pairs.group_start[1]), "pair_tests": tests}
    row["analyze_s"] = best_time(lambda: art.analyze(clip, device), device, repeats)
    for mode in ("fused", "pairs"):
        row[f"warp_{mode}_s"] = best_time(lambda: warp_pen(mode), device, repeats)
    tp = TorchPenetration(shapes, pairs, char_bodies, frames, device)
    pos_t, rot_t = wp.to_torch(pos), wp.to_torch(rot)
    with torch.no_grad():
        row["torch_s"] = best_time(lambda: tp(pos_t, rot_t), device, repeats)
        t_depth, t_worst = tp(pos_t, rot_t)
    w_depth, w_worst = warp_pen("fused")
    t_depth = t_depth.cpu().numpy().astype(np.float64)
    row["rho_max_m"] = float(w_depth.max())
    row["rho_max_abs_diff_m"] = float(np.abs(w_depth - t_depth).max())
    row["worst_pair_agreement"] = float((w_worst == t_worst.cpu().numpy()).mean())
    for key in ("analyze", "warp_fused", "warp_pairs", "torch"):
        s = row[f"{key}_s"]
        row[f"{key}_frames_per_s"] = frames / s
        if key != "analyze":
            row[f"{key}_pair_tests_per_s"] = tests / s
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cpu", help="Warp and torch device: cpu or cuda:0")
    p.add_argument("--frames", type=int, default=10000)
    p.add_argument("--chars", default="1,2,4,8", help="comma-separated character counts")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=None, help="JSON results (default benchmarks/results/analysis_<dev>.json)")
    args = p.parse_args(argv)
    device = wp.get_device(args.device)
    out = Path(args.out or ROOT / "benchmarks" / "results" / f"analysis_{str(device).replace(':', '')}.json")
    rows = []
    print(f"{'chars':>5} {'pairs':>6} {'analyze f/s':>12} {'fused tests/s':>14} {'pairs tests/s':>14} "
          f"{'torch tests/s':>14} {'max |d rho|':>11}")
    for chars in [int(x) for x in args.chars.split(",")]:
        r = bench(args.frames, chars, device, args.repeats)
        rows.append(r)
        print(f"{chars:>5} {r['pairs']:>6} {r['analyze_frames_per_s']:>12.0f} "
              f"{r['warp_fused_pair_tests_per_s']:>14.3e} "
              f"{r['warp_pairs_pair_tests_per_s']:>14.3e} {r['torch_pair_tests_per_s']:>14.3e} "
              f"{r['rho_max_abs_diff_m']:>11.2e}", flush=True)
        if r["rho_max_abs_diff_m"] > 1e-5:
            print(f"warning: warp and torch rho differ by {r['rho_max_abs_diff_m']:.2e} m", file=sys.stderr)
    result = {"device": str(device), "device_name": wp.get_device(device).name, "machine": platform.machine(),
              "cpu_count": os.cpu_count(), "torch": torch.__version__, "warp": wp.__version__,
              "torch_threads": torch.get_num_threads(), "date": time.strftime("%Y-%m-%d"),
              "command": " ".join(["python", "benchmarks/bench_analysis.py"] + (argv or sys.argv[1:])), "rows": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
