#!/usr/bin/env python3
"""Reference fixtures for `skil-nn`, computed with NumPy only (no burn, no PyTorch).

Regenerate (from the repository root):

    pip install numpy
    python3 framework/nn/scripts/make_fixtures.py

It rewrites `framework/nn/tests/fixtures/*.{json,safetensors}`. Everything is seeded, so a rerun
gives the same files (up to NumPy's float formatting). The tests in `framework/nn/tests/` read
these files; they never run Python.

What is here, each written from the published formulas rather than ported from a framework:

- conv1d, conv_transpose1d, group norm, layer norm, Mish, multi-head attention with a key mask,
  sinusoidal embeddings, all in float64;
- the keypoint encoder (linear embedding + sinusoidal PE over the keypoint index, post-LN
  transformer encoder layers with ReLU, mean over kept tokens);
- Diffusion Policy's ConditionalUnet1D (real-stanford/diffusion_policy,
  `model/diffusion/conditional_unet1d.py`): note its up path has len(down_dims) - 1 levels and
  *every* up level ends in a ConvTranspose1d, and its final Conv1dBlock uses 8 groups;
- diffusers' `squaredcos_cap_v2` betas, `add_noise`, DDIM "leading" timesteps and `step` with
  eta = 0, `set_alpha_to_one`, clip to [-1, 1], for `sample` and `epsilon` prediction, and a full
  10-step sampling loop with a fixed model `f(x, t) = x @ M + 0.01 t c`;
- Diffusion Policy's EMAModel decay (`update_after_step` 0, `inv_gamma` 1, `power` 0.75, min 0,
  max 0.9999) over a few updates;
- Diffusion Policy's "limits" normaliser;
- diffusers' `get_cosine_schedule_with_warmup` and PyTorch's AdamW (decoupled weight decay).

Parameter tensors are stored under `param.<burn module path>` in PyTorch layout (Linear weights
`[out, in]`, Conv1d `[out, in, k]`, ConvTranspose1d `[in, out, k]`); inputs and expected outputs
under `io.<name>`. Tensors are float32 in the files; the math runs in float64.
"""

import json
import math
import os
import struct

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "fixtures")


# ---------------------------------------------------------------- files


def write_safetensors(path, tensors, metadata=None):
    """Minimal safetensors writer: little-endian f32, header JSON, 8-byte header length."""
    header = {}
    blobs = []
    offset = 0
    for name in sorted(tensors):
        a = np.ascontiguousarray(np.asarray(tensors[name], dtype="<f4"))
        raw = a.tobytes()
        header[name] = {
            "dtype": "F32",
            "shape": list(a.shape),
            "data_offsets": [offset, offset + len(raw)],
        }
        blobs.append(raw)
        offset += len(raw)
    if metadata:
        header["__metadata__"] = {k: str(v) for k, v in metadata.items()}
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * ((8 - len(h) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)))
        f.write(h)
        for b in blobs:
            f.write(b)


def f32(a):
    """Rounds to float32 (what the file stores) and back to float64 for the math."""
    return np.asarray(a, dtype=np.float32).astype(np.float64)


def write_json(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f, indent=1)
        f.write("\n")


# ---------------------------------------------------------------- primitives


def mish(x):
    return x * np.tanh(np.logaddexp(0.0, x))


def relu(x):
    return np.maximum(x, 0.0)


def linear(x, w, b):
    """PyTorch layout: w [out, in]."""
    return x @ w.T + b


def conv1d(x, w, b, stride=1, pad=0):
    """x [B, Cin, T], w [Cout, Cin, K] (cross-correlation, zero padding)."""
    bsz, cin, t = x.shape
    cout, cin2, k = w.shape
    assert cin == cin2
    xp = np.zeros((bsz, cin, t + 2 * pad))
    xp[:, :, pad : pad + t] = x
    t_out = (t + 2 * pad - k) // stride + 1
    y = np.zeros((bsz, cout, t_out))
    for o in range(t_out):
        window = xp[:, :, o * stride : o * stride + k]  # [B, Cin, K]
        y[:, :, o] = np.einsum("bik,oik->bo", window, w)
    return y + b[None, :, None]


def conv_transpose1d(x, w, b, stride, pad):
    """x [B, Cin, T], w [Cin, Cout, K]: scatter each input sample, then crop `pad` each side."""
    bsz, cin, t = x.shape
    cin2, cout, k = w.shape
    assert cin == cin2
    full = np.zeros((bsz, cout, (t - 1) * stride + k))
    for i in range(t):
        full[:, :, i * stride : i * stride + k] += np.einsum("bi,iok->bok", x[:, :, i], w)
    t_out = (t - 1) * stride - 2 * pad + k
    return full[:, :, pad : pad + t_out] + b[None, :, None]


def group_norm(x, groups, gamma, beta, eps=1e-5):
    bsz, c, t = x.shape
    g = x.reshape(bsz, groups, (c // groups) * t)
    mean = g.mean(axis=2, keepdims=True)
    var = ((g - mean) ** 2).mean(axis=2, keepdims=True)
    g = (g - mean) / np.sqrt(var + eps)
    return g.reshape(bsz, c, t) * gamma[None, :, None] + beta[None, :, None]


def layer_norm(x, gamma, beta, eps=1e-5):
    mean = x.mean(axis=-1, keepdims=True)
    var = ((x - mean) ** 2).mean(axis=-1, keepdims=True)
    return (x - mean) / np.sqrt(var + eps) * gamma + beta


def softmax(x, axis=-1):
    m = x.max(axis=axis, keepdims=True)
    e = np.exp(x - m)
    return e / e.sum(axis=axis, keepdims=True)


# ---------------------------------------------------------------- parameters


class Params:
    """Seeded parameters by name, rounded to float32 so the file and the math agree."""

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)
        self.p = {}

    def uniform(self, name, shape, bound):
        v = f32(self.rng.uniform(-bound, bound, size=shape))
        self.p[name] = v
        return v

    def around_one(self, name, shape):
        v = f32(1.0 + 0.2 * self.rng.standard_normal(shape))
        self.p[name] = v
        return v

    def small(self, name, shape):
        v = f32(0.2 * self.rng.standard_normal(shape))
        self.p[name] = v
        return v

    def linear(self, name, d_in, d_out):
        bound = 1.0 / math.sqrt(d_in)
        w = self.uniform(f"{name}.weight", (d_out, d_in), bound)
        b = self.uniform(f"{name}.bias", (d_out,), bound)
        return w, b

    def conv(self, name, c_in, c_out, k):
        bound = 1.0 / math.sqrt(c_in * k)
        w = self.uniform(f"{name}.weight", (c_out, c_in, k), bound)
        b = self.uniform(f"{name}.bias", (c_out,), bound)
        return w, b

    def conv_t(self, name, c_in, c_out, k):
        bound = 1.0 / math.sqrt(c_out * k)
        w = self.uniform(f"{name}.weight", (c_in, c_out, k), bound)
        b = self.uniform(f"{name}.bias", (c_out,), bound)
        return w, b

    def norm(self, name, c):
        return self.around_one(f"{name}.gamma", (c,)), self.small(f"{name}.beta", (c,))

    def tensors(self):
        return {f"param.{k}": v for k, v in self.p.items()}


# ---------------------------------------------------------------- keypoint encoder


def sinusoidal_pe(n, d):
    """pe[pos, 2i] = sin(pos / 10000^(2i/d)), pe[pos, 2i+1] = cos(same angle)."""
    pe = np.zeros((n, d))
    for pos in range(n):
        for j in range(d):
            i2 = j - (j % 2)
            angle = pos / (10000.0 ** (i2 / d))
            pe[pos, j] = math.sin(angle) if j % 2 == 0 else math.cos(angle)
    return pe


def make_encoder(p, d_in, d, heads, d_ff, layers):
    enc = {"embed": p.linear("embed", d_in, d), "layers": [], "d": d, "heads": heads}
    for i in range(layers):
        q = f"layers.{i}"
        enc["layers"].append(
            {
                "q": p.linear(f"{q}.self_attn.query", d, d),
                "k": p.linear(f"{q}.self_attn.key", d, d),
                "v": p.linear(f"{q}.self_attn.value", d, d),
                "o": p.linear(f"{q}.self_attn.output", d, d),
                "norm_1": p.norm(f"{q}.norm_1", d),
                "ff_1": p.linear(f"{q}.linear_1", d, d_ff),
                "ff_2": p.linear(f"{q}.linear_2", d_ff, d),
                "norm_2": p.norm(f"{q}.norm_2", d),
            }
        )
    return enc


def encoder_forward(enc, x, keep):
    """x [B, N, d_in], keep [B, N] in {0, 1}; returns [B, d]."""
    bsz, n, _ = x.shape
    d, h = enc["d"], enc["heads"]
    dh = d // h
    y = linear(x, *enc["embed"]) + sinusoidal_pe(n, d)[None]
    for L in enc["layers"]:
        q = linear(y, *L["q"]).reshape(bsz, n, h, dh).transpose(0, 2, 1, 3)
        k = linear(y, *L["k"]).reshape(bsz, n, h, dh).transpose(0, 2, 1, 3)
        v = linear(y, *L["v"]).reshape(bsz, n, h, dh).transpose(0, 2, 1, 3)
        scores = q @ k.transpose(0, 1, 3, 2) / math.sqrt(dh)  # [B, H, Nq, Nk]
        scores = np.where(keep[:, None, None, :] > 0.5, scores, -np.inf)
        att = softmax(scores, axis=-1) @ v  # [B, H, N, dh]
        att = att.transpose(0, 2, 1, 3).reshape(bsz, n, d)
        y = layer_norm(y + linear(att, *L["o"]), *L["norm_1"])
        ff = linear(relu(linear(y, *L["ff_1"])), *L["ff_2"])
        y = layer_norm(y + ff, *L["norm_2"])
    w = keep[:, :, None]
    return (y * w).sum(axis=1) / w.sum(axis=1)


def encoder_fixture():
    n_kp = 5
    d_in, d, heads, d_ff, layers = n_kp + 3, 16, 4, 32, 2
    p = Params(1)
    enc = make_encoder(p, d_in, d, heads, d_ff, layers)
    rng = np.random.default_rng(11)
    bsz = 3
    x = f32(rng.standard_normal((bsz, n_kp, d_in)))
    ones = np.ones((bsz, n_kp))
    keep = np.array(
        [[1, 1, 1, 1, 1], [1, 0, 1, 1, 0], [0, 0, 1, 0, 0]], dtype=np.float64
    )
    t = p.tensors()
    t["io.x"] = x
    t["io.keep"] = keep
    t["io.out"] = encoder_forward(enc, x, ones)
    t["io.out_masked"] = encoder_forward(enc, x, keep)
    meta = dict(d_input=d_in, d_model=d, n_heads=heads, d_ff=d_ff, n_layers=layers)
    write_safetensors(os.path.join(OUT, "encoder.safetensors"), t, meta)


# ---------------------------------------------------------------- U-Net


def timestep_embedding(t, dim):
    """Diffusion Policy's SinusoidalPosEmb: [sin(t f), cos(t f)], f = exp(-ln(1e4) i/(half-1))."""
    half = dim // 2
    freqs = np.exp(np.arange(half) * -(math.log(10000.0) / (half - 1)))
    arg = t[:, None] * freqs[None, :]
    return np.concatenate([np.sin(arg), np.cos(arg)], axis=-1)


def make_conv_block(p, name, c_in, c_out, k, groups):
    return {"conv": p.conv(f"{name}.conv", c_in, c_out, k), "norm": p.norm(f"{name}.norm", c_out),
            "groups": groups, "k": k}


def conv_block(b, x):
    w, bias = b["conv"]
    y = conv1d(x, w, bias, 1, b["k"] // 2)
    return mish(group_norm(y, b["groups"], *b["norm"]))


def make_res(p, name, c_in, c_out, cond_dim, k, groups):
    r = {
        "block_1": make_conv_block(p, f"{name}.block_1", c_in, c_out, k, groups),
        "block_2": make_conv_block(p, f"{name}.block_2", c_out, c_out, k, groups),
        "cond": p.linear(f"{name}.cond_encoder", cond_dim, 2 * c_out),
        "c_out": c_out,
    }
    if c_in != c_out:
        r["residual"] = p.conv(f"{name}.residual_conv", c_in, c_out, 1)
    return r


def res_forward(r, x, cond):
    out = conv_block(r["block_1"], x)
    embed = linear(mish(cond), *r["cond"])  # [B, 2C]
    c = r["c_out"]
    scale = embed[:, :c, None]
    bias = embed[:, c:, None]
    out = scale * out + bias
    out = conv_block(r["block_2"], out)
    res = conv1d(x, *r["residual"]) if "residual" in r else x
    return out + res


def make_unet(p, input_dim, cond_global, dsed, down_dims, k, groups):
    cond_dim = dsed + cond_global
    all_dims = [input_dim] + list(down_dims)
    in_out = list(zip(all_dims[:-1], all_dims[1:]))
    u = {"dsed": dsed}
    u["step_1"] = p.linear("diffusion_step_encoder.linear_1", dsed, 4 * dsed)
    u["step_2"] = p.linear("diffusion_step_encoder.linear_2", 4 * dsed, dsed)
    u["down"] = []
    for i, (di, do) in enumerate(in_out):
        name = f"down_modules.{i}"
        lvl = {
            "res_1": make_res(p, f"{name}.res_1", di, do, cond_dim, k, groups),
            "res_2": make_res(p, f"{name}.res_2", do, do, cond_dim, k, groups),
        }
        if i < len(in_out) - 1:
            lvl["down"] = p.conv(f"{name}.downsample", do, do, 3)
        u["down"].append(lvl)
    mid = all_dims[-1]
    u["mid"] = [make_res(p, f"mid_modules.{i}", mid, mid, cond_dim, k, groups) for i in range(2)]
    u["up"] = []
    for i, (di, do) in enumerate(reversed(in_out[1:])):
        name = f"up_modules.{i}"
        u["up"].append(
            {
                "res_1": make_res(p, f"{name}.res_1", do * 2, di, cond_dim, k, groups),
                "res_2": make_res(p, f"{name}.res_2", di, di, cond_dim, k, groups),
                "up": p.conv_t(f"{name}.upsample", di, di, 4),
            }
        )
    start = down_dims[0]
    u["final_block"] = make_conv_block(p, "final_block", start, start, k, 8)
    u["final_conv"] = p.conv("final_conv", start, input_dim, 1)
    return u


def unet_forward(u, sample, t, gcond):
    """sample [B, T, A], t [B], gcond [B, C] -> [B, T, A]."""
    x = sample.transpose(0, 2, 1)
    emb = timestep_embedding(t, u["dsed"])
    emb = linear(mish(linear(emb, *u["step_1"])), *u["step_2"])
    cond = np.concatenate([emb, gcond], axis=-1)
    h = []
    for lvl in u["down"]:
        x = res_forward(lvl["res_1"], x, cond)
        x = res_forward(lvl["res_2"], x, cond)
        h.append(x)
        if "down" in lvl:
            x = conv1d(x, *lvl["down"], stride=2, pad=1)
    for r in u["mid"]:
        x = res_forward(r, x, cond)
    for lvl in u["up"]:
        x = np.concatenate([x, h.pop()], axis=1)
        x = res_forward(lvl["res_1"], x, cond)
        x = res_forward(lvl["res_2"], x, cond)
        x = conv_transpose1d(x, *lvl["up"], stride=2, pad=1)
    x = conv_block(u["final_block"], x)
    x = conv1d(x, *u["final_conv"])
    return x.transpose(0, 2, 1)


def unet_fixture(file, seed, down_dims, k, groups, horizons):
    input_dim, cond_global, dsed = 3, 5, 8
    p = Params(seed)
    u = make_unet(p, input_dim, cond_global, dsed, down_dims, k, groups)
    rng = np.random.default_rng(seed + 100)
    t = p.tensors()
    bsz = 2
    for hz in horizons:
        sample = f32(rng.standard_normal((bsz, hz, input_dim)))
        ts = np.array([3.0, 71.0])
        gcond = f32(rng.standard_normal((bsz, cond_global)))
        t[f"io.h{hz}.sample"] = sample
        t[f"io.h{hz}.timestep"] = ts
        t[f"io.h{hz}.cond"] = gcond
        t[f"io.h{hz}.out"] = unet_forward(u, sample, ts, gcond)
    meta = dict(input_dim=input_dim, global_cond_dim=cond_global, diffusion_step_embed_dim=dsed,
                down_dims=down_dims, kernel_size=k, n_groups=groups)
    write_safetensors(os.path.join(OUT, file), t, meta)


# ---------------------------------------------------------------- schedules


def squaredcos_cap_v2(n, max_beta=0.999):
    def alpha_bar(s):
        return math.cos((s + 0.008) / 1.008 * math.pi / 2) ** 2

    return np.array(
        [min(1 - alpha_bar((i + 1) / n) / alpha_bar(i / n), max_beta) for i in range(n)]
    )


def ddim_step(acp, model_output, t, x, step_ratio, prediction, clip=1.0):
    prev = t - step_ratio
    a_t = acp[t]
    a_prev = acp[prev] if prev >= 0 else 1.0  # set_alpha_to_one
    b_t = 1 - a_t
    if prediction == "epsilon":
        x0 = (x - math.sqrt(b_t) * model_output) / math.sqrt(a_t)
        eps = model_output
    else:
        x0 = model_output
        eps = (x - math.sqrt(a_t) * x0) / math.sqrt(b_t)
    x0 = np.clip(x0, -clip, clip)
    return math.sqrt(a_prev) * x0 + math.sqrt(1 - a_prev) * eps


def schedule_fixture():
    n_train, n_inf = 100, 10
    betas = squaredcos_cap_v2(n_train)
    acp = np.cumprod(1 - betas)
    step_ratio = n_train // n_inf
    timesteps = [int(round(i * step_ratio)) for i in range(n_inf)][::-1]
    rng = np.random.default_rng(21)

    # add_noise
    x0 = f32(rng.uniform(-1, 1, (3, 4, 2)))
    noise = f32(rng.standard_normal((3, 4, 2)))
    ts = [0, 37, 99]
    noisy = np.stack(
        [math.sqrt(acp[t]) * x0[i] + math.sqrt(1 - acp[t]) * noise[i] for i, t in enumerate(ts)]
    )

    # Fixed "model": f(x, t) = x @ M + 0.01 t c.
    a = 3
    m = f32(rng.uniform(-0.6, 0.6, (a, a)))
    c = f32(rng.uniform(-1, 1, (a,)))
    x_t = f32(rng.standard_normal((2, 4, a)))
    runs = {}
    for prediction in ["sample", "epsilon"]:
        x = x_t.copy()
        traj = []
        for t in timesteps:
            out = x @ m + 0.01 * t * c
            x = ddim_step(acp, out, t, x, step_ratio, prediction)
            traj.append(x.reshape(-1).tolist())
        runs[prediction] = {"trajectory": traj, "final": x.reshape(-1).tolist()}

    write_json(
        os.path.join(OUT, "schedule.json"),
        {
            "num_train_timesteps": n_train,
            "num_inference_steps": n_inf,
            "betas": betas.tolist(),
            "alphas_cumprod": acp.tolist(),
            "ddim_timesteps": timesteps,
            "add_noise": {
                "shape": list(x0.shape),
                "x0": x0.reshape(-1).tolist(),
                "noise": noise.reshape(-1).tolist(),
                "timesteps": ts,
                "noisy": noisy.reshape(-1).tolist(),
            },
            "ddim": {
                "shape": list(x_t.shape),
                "model_matrix": m.reshape(-1).tolist(),
                "model_bias": c.tolist(),
                "model": "out = x @ model_matrix (row-major [A, A]) + 0.01 * t * model_bias",
                "x_T": x_t.reshape(-1).tolist(),
                "runs": runs,
            },
        },
    )


# ---------------------------------------------------------------- EMA, normaliser, lr, AdamW


def ema_decay(optimization_step, power=0.75, inv_gamma=1.0, min_v=0.0, max_v=0.9999,
              update_after_step=0):
    step = max(0, optimization_step - update_after_step - 1)
    value = 1 - (1 + step / inv_gamma) ** -power
    if step <= 0:
        return 0.0
    return max(min_v, min(value, max_v))


def ema_fixture():
    """A Linear(3, 2) and a Conv1d(2, 2, k3) updated 6 times."""
    rng = np.random.default_rng(31)
    shapes = {
        "linear.weight": (2, 3), "linear.bias": (2,),
        "conv.weight": (2, 2, 3), "conv.bias": (2,),
    }
    init = {k: f32(rng.standard_normal(s)) for k, s in shapes.items()}
    ema = {k: v.copy() for k, v in init.items()}
    steps = []
    for i in range(6):
        new = {k: f32(rng.standard_normal(s)) for k, s in shapes.items()}
        d = ema_decay(i)
        ema = {k: d * ema[k] + (1 - d) * new[k] for k in ema}
        steps.append({
            "params": {k: v.reshape(-1).tolist() for k, v in new.items()},
            "decay": d,
            "ema": {k: v.reshape(-1).tolist() for k, v in ema.items()},
        })
    write_json(os.path.join(OUT, "ema.json"), {
        "shapes": {k: list(s) for k, s in shapes.items()},
        "init": {k: v.reshape(-1).tolist() for k, v in init.items()},
        "steps": steps,
        # The decay alone at larger steps (to see the clamp at 0.9999).
        "decay_at": {str(s): ema_decay(s) for s in [0, 1, 2, 3, 10, 100, 1000, 100000, 10**7]},
    })


def normalizer_fixture():
    rng = np.random.default_rng(41)
    data = rng.uniform(-3, 5, (20, 4))
    data[:, 1] = data[:, 1] * 0.01 + 2.0
    data[:, 2] = 0.7 + rng.uniform(0, 5e-5, 20)  # range < 1e-4: only re-centred
    data = f32(data)
    lo, hi = data.min(axis=0), data.max(axis=0)
    rng_ = hi - lo
    ignore = rng_ < 1e-4
    rng_ = np.where(ignore, 2.0, rng_)
    scale = 2.0 / rng_
    offset = -1.0 - scale * lo
    offset = np.where(ignore, 0.0 - lo, offset)
    x = f32(rng.uniform(-4, 6, (5, 4)))
    write_json(os.path.join(OUT, "normalizer.json"), {
        "data": data.tolist(),
        "scale": scale.tolist(),
        "offset": offset.tolist(),
        "x": x.tolist(),
        "normalized": (x * scale + offset).tolist(),
        "data_normalized": (data * scale + offset).tolist(),
    })


def cosine_warmup(step, warmup, total, cycles=0.5):
    if step < warmup:
        return step / max(1, warmup)
    progress = (step - warmup) / max(1, total - warmup)
    return max(0.0, 0.5 * (1.0 + math.cos(math.pi * cycles * 2.0 * progress)))


def lr_and_adamw_fixture():
    base, warmup, total = 1e-3, 5, 20
    lrs = [base * cosine_warmup(s, warmup, total) for s in range(total + 3)]

    # PyTorch AdamW on one parameter vector with the loss sum(p * g_k) (so grad = g_k).
    rng = np.random.default_rng(51)
    b1, b2, eps, wd = 0.95, 0.999, 1e-8, 0.1
    p = f32(rng.standard_normal(6))
    p0 = p.copy()
    grads = [f32(rng.standard_normal(6)) for _ in range(6)]
    m = np.zeros(6)
    v = np.zeros(6)
    # Steps 1..6 of the schedule (warm-up lr 0 at step 0 would be a no-op).
    step_lrs = [base * cosine_warmup(s + 1, warmup, total) for s in range(6)]
    params = []
    for k, (g, lr) in enumerate(zip(grads, step_lrs), start=1):
        p = p * (1 - lr * wd)
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        mhat = m / (1 - b1 ** k)
        vhat = v / (1 - b2 ** k)
        p = p - lr * mhat / (np.sqrt(vhat) + eps)
        params.append(p.tolist())
    write_json(os.path.join(OUT, "optim.json"), {
        "base_lr": base, "warmup_steps": warmup, "total_steps": total,
        "lrs": lrs,
        "adamw": {
            "beta_1": b1, "beta_2": b2, "epsilon": eps, "weight_decay": wd,
            "init": p0.tolist(),
            "grads": [g.tolist() for g in grads],
            "lrs": step_lrs,
            "params": params,
        },
    })


def main():
    os.makedirs(OUT, exist_ok=True)
    encoder_fixture()
    unet_fixture("unet_2level.safetensors", 2, [8, 16], 5, 4, [4, 8])
    unet_fixture("unet_3level.safetensors", 3, [8, 8, 16], 3, 4, [8])
    schedule_fixture()
    ema_fixture()
    normalizer_fixture()
    lr_and_adamw_fixture()
    for name in sorted(os.listdir(OUT)):
        print(f"{name}: {os.path.getsize(os.path.join(OUT, name))} bytes")


if __name__ == "__main__":
    main()
