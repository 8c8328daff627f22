#!/usr/bin/env python3
"""make_seed_corpus.py FRAMES_FILE OUT_DIR — seed corpus for the decoder fuzzers.

The Rust fuzz targets (fuzz/) ship no corpus (cargo-fuzz keeps fuzz/corpus/ local), so the
seeds are derived from the shared contract file: every frame and invalid frame alone, all
valid frames as one stream, each valid frame with one byte flipped, a stream with junk in
front, and streams cut at every chunk size the fuzz targets' first byte can pick.
Deterministic (fixed seed). Must not write outside OUT_DIR."""
import os
import random
import sys

frames_file, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)
good, bad = [], []
for line in open(frames_file):
    t = line.split()
    if not t or t[0].startswith("#"):
        continue
    if t[0] == "ok":
        good.append(bytes.fromhex(t[5]))
    elif t[0] == "bad":
        bad.append(bytes.fromhex(t[2]))
rng = random.Random(15)
seeds = []
seeds += good + bad
stream = b"".join(good)
seeds.append(stream)
for f in good:
    for _ in range(4):
        g = bytearray(f)
        i = rng.randrange(len(g))
        g[i] ^= 1 << rng.randrange(8)
        seeds.append(bytes(g))
seeds.append(bytes(rng.randrange(1, 256) for _ in range(100)) + b"\x00" + stream)
for c in range(32):  # first byte c: chunk size c + 1 in the fuzz targets
    seeds.append(bytes([c]) + stream + b"".join(bad))
for i, s in enumerate(seeds):
    with open(os.path.join(out, f"seed-{i:03d}"), "wb") as fh:
        fh.write(s)
print(f"{len(seeds)} seeds in {out}")
