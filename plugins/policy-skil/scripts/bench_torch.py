#!/usr/bin/env python3
"""PyTorch twin of `benches/inference.rs`: the CPU-preset SKIL network with the same widths.

Encoder: Linear(N+3 -> 64) + sinusoidal PE, 1 post-LN TransformerEncoderLayer (d 64, 4 heads,
FF 128, dropout 0.1, ReLU), mean of the kept tokens. Fusion: Linear(T_o*(64+S) -> 128) -> Mish
-> Linear(128 -> 64). Head: Diffusion Policy's ConditionalUnet1D, down_dims [64, 128], kernel
5, 8 groups, step embedding 64, FiLM with scale. N 20, S 9, A 4, T_o 2, T_p 4.

Measures, on `--threads` threads (default 2, as the Rust bench with RAYON_NUM_THREADS=2):
  - inference of one chunk, DDIM 10 steps, sample prediction, batch 1 and the 20-sample
    ensemble with 20 % token dropout (encoder once, U-Net 10 times), median over samples;
  - one AdamW training step at batch 64 (sample-prediction MSE).

Usage: python3 scripts/bench_torch.py [--threads 2] [--iters 50] [--preset paper --batch 256]
Requires torch. PyPI's default Linux wheel (a CUDA build, ~5 GB with its dependencies) runs on the
CPU: python3 -m venv /tmp/tv && /tmp/tv/bin/pip install torch numpy, then
/tmp/tv/bin/python scripts/bench_torch.py (measured with torch 2.15.0).
"""

import argparse
import itertools
import math
import time

import torch
import torch.nn.functional as F
from torch import nn

N, S, A, T_O, T_P = 20, 9, 4, 2, 4
D, HEADS, FF = 64, 4, 128
FUSION_HIDDEN, COND = 128, 64
DOWN_DIMS, KERNEL, GROUPS, STEP_EMB = [64, 128], 5, 8, 64


def sinusoidal_positions(n, d):
    pe = torch.zeros(n, d)
    pos = torch.arange(n, dtype=torch.float64)[:, None]
    i2 = torch.arange(0, d, 2, dtype=torch.float64)
    angle = pos / (10000.0 ** (i2 / d))
    pe[:, 0::2] = torch.sin(angle).float()
    pe[:, 1::2] = torch.cos(angle).float()
    return pe


class KeypointEncoder(nn.Module):
    def __init__(self):
        super().__init__()
        self.embed = nn.Linear(N + 3, D)
        self.layer = nn.TransformerEncoderLayer(
            D,
            HEADS,
            FF,
            dropout=0.1,
            activation="relu",
            batch_first=True,
            norm_first=False,
        )
        self.register_buffer("pe", sinusoidal_positions(N, D))

    def forward(self, x, keep=None):  # x [B, N, N+3], keep [B, N] bool
        y = self.embed(x) + self.pe
        y = self.layer(y, src_key_padding_mask=None if keep is None else ~keep)
        if keep is None:
            return y.mean(1)
        k = keep.float().unsqueeze(-1)
        return (y * k).sum(1) / k.sum(1).clamp_min(1.0)


class Conv1dBlock(nn.Module):
    def __init__(self, cin, cout, k, groups=8):
        super().__init__()
        self.block = nn.Sequential(
            nn.Conv1d(cin, cout, k, padding=k // 2),
            nn.GroupNorm(groups, cout),
            nn.Mish(),
        )

    def forward(self, x):
        return self.block(x)


class CondResBlock(nn.Module):
    def __init__(self, cin, cout, cond_dim, k, groups):
        super().__init__()
        self.b1 = Conv1dBlock(cin, cout, k, groups)
        self.b2 = Conv1dBlock(cout, cout, k, groups)
        self.cond = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * cout))
        self.res = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()
        self.cout = cout

    def forward(self, x, c):
        out = self.b1(x)
        e = self.cond(c).unsqueeze(-1)
        out = e[:, : self.cout] * out + e[:, self.cout :]
        return self.b2(out) + self.res(x)


class SinusoidalPosEmb(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.dim = dim

    def forward(self, t):
        half = self.dim // 2
        f = math.log(10000) / (half - 1)
        f = torch.exp(torch.arange(half) * -f)
        a = t[:, None] * f[None, :]
        return torch.cat([a.sin(), a.cos()], -1)


class ConditionalUnet1D(nn.Module):
    def __init__(self, input_dim, global_cond_dim):
        super().__init__()
        dims = [input_dim] + DOWN_DIMS
        d = STEP_EMB
        self.step = nn.Sequential(
            SinusoidalPosEmb(d), nn.Linear(d, 4 * d), nn.Mish(), nn.Linear(4 * d, d)
        )
        cd = d + global_cond_dim
        io = list(itertools.pairwise(dims))
        self.down = nn.ModuleList()
        for i, (a, b) in enumerate(io):
            last = i == len(io) - 1
            self.down.append(
                nn.ModuleList(
                    [
                        CondResBlock(a, b, cd, KERNEL, GROUPS),
                        CondResBlock(b, b, cd, KERNEL, GROUPS),
                        nn.Conv1d(b, b, 3, 2, 1) if not last else nn.Identity(),
                    ]
                )
            )
        m = dims[-1]
        self.mid = nn.ModuleList(
            [
                CondResBlock(m, m, cd, KERNEL, GROUPS),
                CondResBlock(m, m, cd, KERNEL, GROUPS),
            ]
        )
        self.up = nn.ModuleList()
        for a, b in reversed(io[1:]):
            self.up.append(
                nn.ModuleList(
                    [
                        CondResBlock(2 * b, a, cd, KERNEL, GROUPS),
                        CondResBlock(a, a, cd, KERNEL, GROUPS),
                        nn.ConvTranspose1d(a, a, 4, 2, 1),
                    ]
                )
            )
        self.final = nn.Sequential(
            Conv1dBlock(DOWN_DIMS[0], DOWN_DIMS[0], KERNEL),
            nn.Conv1d(DOWN_DIMS[0], input_dim, 1),
        )

    def forward(self, x, t, g):  # x [B, T, A]
        x = x.transpose(1, 2)
        c = torch.cat([self.step(t), g], -1)
        skips = []
        for r1, r2, down in self.down:
            x = r2(r1(x, c), c)
            skips.append(x)
            x = down(x)
        for r in self.mid:
            x = r(x, c)
        for r1, r2, up in self.up:
            x = torch.cat([x, skips.pop()], 1)
            x = up(r2(r1(x, c), c))
        return self.final(x).transpose(1, 2)


class Skil(nn.Module):
    def __init__(self):
        super().__init__()
        self.encoder = KeypointEncoder()
        self.fusion = nn.Sequential(
            nn.Linear(T_O * (D + S), FUSION_HIDDEN),
            nn.Mish(),
            nn.Linear(FUSION_HIDDEN, COND),
        )
        self.unet = ConditionalUnet1D(A, COND)

    def condition(self, desc, state, keep=None):  # desc [B, T_o, N, N+3]
        b = desc.shape[0]
        w = self.encoder(desc.reshape(b * T_O, N, N + 3), keep).reshape(b, T_O * D)
        return self.fusion(torch.cat([w, state.reshape(b, T_O * S)], -1))


def alphas_cumprod(n=100):
    ab = lambda s: math.cos((s + 0.008) / 1.008 * math.pi / 2) ** 2
    betas = [min(1 - ab((i + 1) / n) / ab(i / n), 0.999) for i in range(n)]
    out, acc = [], 1.0
    for b in betas:
        acc *= 1 - b
        out.append(acc)
    return out


AC = alphas_cumprod()


@torch.no_grad()
def infer(model, desc, state, ensemble, steps=10):
    e = ensemble
    keep = None
    if e > 1:
        keep = torch.ones(e * T_O, N, dtype=torch.bool)
        drop = torch.rand(e * T_O, N).argsort(1)[:, : round(0.2 * N)]
        keep.scatter_(1, drop, False)
    cond = model.condition(desc.expand(e, -1, -1, -1), state.expand(e, -1, -1), keep)
    x = torch.randn(e, T_P, A)
    ratio = 100 // steps
    for t in reversed(range(0, 100, ratio)):
        x0 = model.unet(x, torch.full((e,), float(t)), cond)
        a_t, a_prev = AC[t], (AC[t - ratio] if t - ratio >= 0 else 1.0)
        eps = (x - math.sqrt(a_t) * x0) / math.sqrt(1 - a_t)
        x = math.sqrt(a_prev) * x0.clamp(-1, 1) + math.sqrt(1 - a_prev) * eps
    return x.median(0).values if e > 1 else x[0]


def bench(fn, iters):
    for _ in range(3):
        fn()
    t0 = time.perf_counter()
    for _ in range(iters):
        fn()
    return (time.perf_counter() - t0) / iters


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--iters", type=int, default=50)
    p.add_argument(
        "--preset",
        choices=["cpu", "paper"],
        default="cpu",
        help="paper: the paper preset's widths (encoder 128, U-Net [256, 512, 1024])",
    )
    p.add_argument("--batch", type=int, default=64, help="training batch size")
    args = p.parse_args()
    if args.preset == "paper":
        # The modules read these module-level widths when they are built.
        globals().update(
            D=128,
            HEADS=8,
            FF=512,
            FUSION_HIDDEN=256,
            COND=256,
            DOWN_DIMS=[256, 512, 1024],
            STEP_EMB=256,
        )
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = Skil()
    model.eval()
    desc = torch.rand(1, T_O, N, N + 3)
    state = torch.rand(1, T_O, S)
    for e in (1, 20):
        s = bench(lambda e=e: infer(model, desc, state, e), args.iters)
        print(f"inference, ensemble {e:2d}, DDIM 10: {s * 1e3:.2f} ms")
    model.train()
    opt = torch.optim.AdamW(
        model.parameters(), lr=1e-4, betas=(0.95, 0.999), weight_decay=1e-6
    )
    b = args.batch
    bd, bs = torch.rand(b, T_O, N, N + 3) * 2 - 1, torch.rand(b, T_O, S) * 2 - 1
    act, noise = torch.rand(b, T_P, A) * 2 - 1, torch.randn(b, T_P, A)
    ts = torch.tensor([(i * 37) % 100 for i in range(b)])
    ac = torch.tensor(AC, dtype=torch.float32)[ts][:, None, None]
    noisy = ac.sqrt() * act + (1 - ac).sqrt() * noise

    def step():
        opt.zero_grad()
        pred = model.unet(noisy, ts.float(), model.condition(bd, bs))
        F.mse_loss(pred, act).backward()
        opt.step()

    s = bench(step, args.iters)
    print(
        f"{args.preset} preset training step, batch {b}: {s * 1e3:.2f} ms ({b / s:.0f} samples/s)"
    )


if __name__ == "__main__":
    main()
