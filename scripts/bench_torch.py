"""PyTorch reference of one 3D Foresight policy step, for `foresight bench model`.

Written only for the benchmark: the same architecture as the candle model
(operators/model), on the same weights and inputs, which the Rust bench writes to
a folder (model.safetensors, inputs.safetensors, meta.json). The step is the one
the policy node runs: the new frame's CLS projection and perceiver resampler,
then the backbone over the window of cached frame tokens (the input tokens and
the last step's flow and action queries, as candle runs it with the aux heads
off) and the CVAE action decoder with z = 0. Attention uses torch's fused
scaled_dot_product_attention. Prints one JSON line: p50/p99 in ms and the largest
difference from candle's action output.

Usage: python scripts/bench_torch.py DIR ITERS
"""

import json
import struct
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

DTYPES = {"F32": np.float32, "I64": np.int64, "U32": np.uint32, "U8": np.uint8}


def read_safetensors(path):
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(n))
        data = f.read()
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        a, b = info["data_offsets"]
        arr = np.frombuffer(data[a:b], dtype=DTYPES[info["dtype"]]).reshape(info["shape"])
        out[name] = torch.from_numpy(arr.copy())
    return out


class Reference:
    def __init__(self, w, meta):
        self.w, self.m = w, meta

    def lin(self, x, p):
        return F.linear(x, self.w[p + ".weight"], self.w.get(p + ".bias"))

    def ln(self, x, p):
        return F.layer_norm(x, (x.shape[-1],), self.w[p + ".weight"], self.w[p + ".bias"], 1e-5)

    def heads(self, x, h):
        b, n, d = x.shape
        return x.reshape(b, n, h, d // h).transpose(1, 2)

    def block(self, x, p, h, bias=None):
        y = self.ln(x, p + ".ln_1")
        q, k, v = self.lin(y, p + ".attn.c_attn").chunk(3, dim=-1)
        a = F.scaled_dot_product_attention(self.heads(q, h), self.heads(k, h), self.heads(v, h), attn_mask=bias)
        x = x + self.lin(a.transpose(1, 2).reshape(x.shape), p + ".attn.c_proj")
        y = self.ln(x, p + ".ln_2")
        return x + self.lin(F.gelu(self.lin(y, p + ".mlp.c_fc"), approximate="tanh"), p + ".mlp.c_proj")

    def resampler(self, patches, i):
        m = self.m
        p = f"resampler.{i}"
        lat = self.w[p + ".latents"].unsqueeze(0).expand(patches.shape[0], -1, -1)
        inner = m["resampler_heads"] * m["resampler_head_dim"]
        for j in range(m["resampler_depth"]):
            q_ = f"{p}.layers.{j}"
            med = self.ln(patches, q_ + ".norm_media")
            l = self.ln(lat, q_ + ".norm_latents")
            q = self.lin(l, q_ + ".to_q")
            kv = self.lin(torch.cat([med, l], 1), q_ + ".to_kv")
            k, v = kv[..., :inner], kv[..., inner:]
            h = m["resampler_heads"]
            a = F.scaled_dot_product_attention(self.heads(q, h), self.heads(k, h), self.heads(v, h))
            lat = lat + self.lin(a.transpose(1, 2).reshape(lat.shape[0], lat.shape[1], inner), q_ + ".to_out")
            y = self.ln(lat, q_ + ".norm_ff")
            lat = lat + self.lin(F.gelu(self.lin(y, q_ + ".ff.c_fc"), approximate="tanh"), q_ + ".ff.c_proj")
        return self.ln(lat, p + ".norm")

    def frame_tokens(self, vision):
        pieces = []
        for view in range(self.m["views"]):
            t = vision[:, view]
            pieces.append(self.lin(t[:, :1], "cls_proj"))
            pieces.append(self.lin(self.resampler(t[:, 1:], view), "patch_proj"))
        return torch.cat(pieces, 1)

    def step(self, x, cached):
        m, w = self.m, self.w
        frames = cached + [self.frame_tokens(x["newest"])]
        s = x["language"]
        lang = self.lin(s / (s.pow(2).sum(-1, keepdim=True).sqrt() + 1e-6), "language.proj").unsqueeze(1)
        b = lang.shape[0]
        arm = m["arm_dims"]
        flow_q = w["queries.flow"] + self.lin(x["start_px"] / m["image_size"], "queries.start_coords").mean(1, keepdim=True)
        action_q = w["queries.action"].unsqueeze(0).expand(b, -1, -1)
        pieces = []
        for t, frame in enumerate(frames):
            p = x["proprio"][:, t]
            open_ = (p[:, arm:] > 0.5).float()
            e = self.lin(p[:, :arm], "proprio.arm") + self.lin(torch.cat([1 - open_, open_], -1), "proprio.gripper")
            prop = self.lin(F.gelu(e, approximate="tanh"), "proprio.mix").unsqueeze(1)
            pieces += [lang, frame, prop]
        # As candle at inference: only the last step's flow and action queries
        # (nothing the action depends on attends to the others).
        pieces += [flow_q, action_q]
        h = torch.cat(pieces, 1)
        pos = w["backbone.wpe.weight"][x["pos_steps"]] * x["pos_on"].unsqueeze(1)
        h = h + pos
        for i in range(m["layers"]):
            h = self.block(h, f"backbone.h.{i}", m["heads"], x["mask_bias"])
        h = self.ln(h, "backbone.ln_f")
        query = h[:, m["action_index"]]
        z = torch.zeros(b, m["latent"])
        k = m["action_chunk"]
        d = torch.cat(
            [
                self.lin(z, "action_head.decoder.z").unsqueeze(1),
                self.lin(query, "action_head.decoder.query").unsqueeze(1),
                w["action_head.decoder.tokens"].unsqueeze(0).expand(b, -1, -1),
            ],
            1,
        )
        for i in range(m["cvae_blocks"]):
            d = self.block(d, f"action_head.decoder.blocks.{i}", m["cvae_heads"])
        out = self.lin(self.ln(d[:, 2 : 2 + k], "action_head.decoder.norm"), "action_head.decoder.out")
        return out[..., :arm], out[..., arm]


def main():
    folder, iters = sys.argv[1], int(sys.argv[2])
    torch.set_num_threads(int(json.load(open(f"{folder}/meta.json"))["threads"]))
    meta = json.load(open(f"{folder}/meta.json"))
    w = read_safetensors(f"{folder}/model.safetensors")
    x = read_safetensors(f"{folder}/inputs.safetensors")
    x["pos_steps"] = x["pos_steps"].long()
    cached = [x[f"cached.{i}"] for i in range(meta["history"] - 1)]
    ref = Reference(w, meta)
    with torch.inference_mode():
        arm, grip = ref.step(x, cached)
        diff = max((arm - x["candle_arm"]).abs().max().item(), (grip - x["candle_gripper"]).abs().max().item())
        ms = []
        for _ in range(iters):
            t = time.perf_counter()
            ref.step(x, cached)
            ms.append((time.perf_counter() - t) * 1e3)
    ms.sort()
    q = lambda p: ms[round((len(ms) - 1) * p)]
    print(json.dumps({"p50_ms": q(0.5), "p99_ms": q(0.99), "max_abs_diff": diff, "torch": torch.__version__, "threads": torch.get_num_threads()}))


if __name__ == "__main__":
    main()
