#!/usr/bin/env python3
"""The neural models of orthotact in PyTorch, timed the way benches/chatemg.rs times them.

Reads the Rust side's timings from DIR/rust_neural.json (written by
`ORTHOTACT_BENCH_OUT=DIR cargo bench --bench chatemg`), runs the identical architectures here on
one thread, and prints one side-by-side table. Run it through scripts/bench_torch.sh.
"""
import json
import math
import sys
import time
import warnings

# The wheel's venv has no numpy; nothing here needs it.
warnings.filterwarnings("ignore", message="Failed to initialize NumPy")
import torch  # noqa: E402
import torch.nn as nn  # noqa: E402
import torch.nn.functional as F  # noqa: E402

CHANNELS = 8


class Block(nn.Module):
    def __init__(self, width, heads):
        super().__init__()
        self.ln1, self.ln2 = nn.LayerNorm(width), nn.LayerNorm(width)
        self.qkv, self.out = nn.Linear(width, 3 * width), nn.Linear(width, width)
        self.fc1, self.fc2 = nn.Linear(width, 4 * width), nn.Linear(4 * width, width)
        self.heads = heads

    def forward(self, x, cache=None):
        b, t, w = x.shape
        dh = w // self.heads
        q, k, v = self.qkv(self.ln1(x)).split(w, dim=2)
        q, k, v = (z.view(b, t, self.heads, dh).transpose(1, 2) for z in (q, k, v))
        if cache is not None:
            if cache.get("k") is not None:
                k = torch.cat([cache["k"], k], 2)
                v = torch.cat([cache["v"], v], 2)
            cache["k"], cache["v"] = k, v
        past = k.shape[2] - t
        att = q @ k.transpose(-2, -1) / math.sqrt(dh)
        rows = torch.arange(t).view(t, 1) + past
        cols = torch.arange(k.shape[2]).view(1, -1)
        att = att.masked_fill(cols > rows, float("-inf")).softmax(-1)
        y = (att @ v).transpose(1, 2).reshape(b, t, w)
        x = x + self.out(y)
        return x + self.fc2(F.gelu(self.fc1(self.ln2(x))))


class Branch(nn.Module):
    def __init__(self, cfg, tables):
        super().__init__()
        self.tokens = nn.ModuleList(nn.Embedding(cfg["vocab"], cfg["width"]) for _ in range(tables))
        self.pos = nn.Embedding(cfg["context"], cfg["width"])
        self.blocks = nn.ModuleList(Block(cfg["width"], cfg["heads"]) for _ in range(cfg["blocks"]))
        self.ln = nn.LayerNorm(cfg["width"])

    def forward(self, frames, start, caches=None):
        x = sum(table(frames[:, :, c]) for c, table in enumerate(self.tokens))
        x = x + self.pos(torch.arange(start, start + frames.shape[1]))
        for i, block in enumerate(self.blocks):
            x = block(x, None if caches is None else caches[i])
        return self.ln(x)


class ChatEmg(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.own, self.context = Branch(cfg, 1), Branch(cfg, CHANNELS)
        self.latent = nn.Linear(2 * cfg["width"], cfg["width"])
        self.head = nn.Linear(cfg["width"], cfg["vocab"])
        self.cfg = cfg

    def logits(self, frames, start=0, cache=None):
        own = self.own(frames[:, :, :1], start, None if cache is None else cache["own"])
        ctx = self.context(frames, start, None if cache is None else cache["context"])
        return self.head(F.gelu(self.latent(torch.cat([own, ctx], 2))))

    @torch.no_grad()
    def generate(self, prompts, length, cached, temperature=0.8, top_k=200):
        seqs = prompts.clone()  # [B, T, 8]
        cache = {"own": [{} for _ in self.own.blocks], "context": [{} for _ in self.context.blocks]}
        seen = 0
        while seqs.shape[1] < length:
            fed = seqs[:, seen:] if cached else seqs
            start = seen if cached else 0
            batch = torch.cat([torch.roll(fed, -c, dims=2) for c in range(CHANNELS)], 0)
            logits = self.logits(batch, start, cache if cached else None)[:, -1] / temperature
            values, indices = logits.topk(min(top_k, logits.shape[-1]), -1)
            pick = torch.multinomial(values.softmax(-1), 1)
            tokens = indices.gather(1, pick).view(CHANNELS, -1).t()  # [B, 8]
            if cached:
                seen = seqs.shape[1]
            seqs = torch.cat([seqs, tokens.unsqueeze(1)], 1)
        return seqs


SMALL = {"vocab": 1000, "context": 256, "width": 32, "heads": 2, "blocks": 2}
PAPER = {"vocab": 1000, "context": 256, "width": 256, "heads": 8, "blocks": 12}


def time_generation(cfg, prompts, prompt, length, cached):
    torch.manual_seed(0)
    model = ChatEmg(cfg).eval()
    p = torch.randint(0, 1000, (prompts, prompt, CHANNELS))
    start = time.perf_counter()
    out = model.generate(p, length, cached)
    assert out.shape[1] == length
    return time.perf_counter() - start


def time_finetune(n):
    torch.manual_seed(0)
    model = nn.Sequential(nn.Flatten(), nn.Linear(1600, 512), nn.ReLU(), nn.Linear(512, 128), nn.ReLU(),
                          nn.Linear(128, 3))
    x, y = torch.rand(n, 200, 8) * 2 - 1, torch.randint(0, 3, (n,))
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    start = time.perf_counter()
    for _ in range(3):
        for idx in torch.randperm(n).split(32):
            opt.zero_grad()
            F.cross_entropy(model(x[idx]), y[idx]).backward()
            opt.step()
    return time.perf_counter() - start


def main():
    out_dir = sys.argv[1]
    rust = json.load(open(f"{out_dir}/rust_neural.json"))
    torch.set_num_threads(1)
    s, p = rust["chatemg_small"], rust["chatemg_paper"]
    rows = [
        (f"ChatEMG small, {s['prompts']} prompts {s['prompt']}→{s['len']}, KV cache", s["cached_s"],
         time_generation(SMALL, s["prompts"], s["prompt"], s["len"], True)),
        (f"ChatEMG small, {s['prompts']} prompts {s['prompt']}→{s['len']}, no cache", s["uncached_s"],
         time_generation(SMALL, s["prompts"], s["prompt"], s["len"], False)),
        (f"ChatEMG paper, {p['prompts']} prompts, {p['steps']} steps after a {p['prompt']}-frame prompt",
         p["cached_s"], time_generation(PAPER, p["prompts"], p["prompt"], p["prompt"] + p["steps"], True)),
        (f"MetaEMG fine-tune, paper network, 3 epochs on {rust['metaemg_support_windows']} windows",
         rust["metaemg_finetune_s"], time_finetune(rust["metaemg_support_windows"])),
    ]
    print(f"one thread each; torch {torch.__version__}\n")
    print("| task | orthotact (tch) | PyTorch | ratio |")
    print("|---|---:|---:|---:|")
    for name, r, t in rows:
        print(f"| {name} | {r:.2f} s | {t:.2f} s | {t / r:.2f}× |")


if __name__ == "__main__":
    main()
