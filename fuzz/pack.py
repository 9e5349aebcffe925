#!/usr/bin/env python3
"""Packs each minimised corpus in fuzz/corpus/TARGET into one file fuzz/replay/TARGET.corpus
for the replay tests in `cargo test` (crates/*/tests/fuzz_corpus.rs).

Format: for each input, sorted by file name, its length as an 8-byte little-endian integer
followed by its bytes. Inputs larger than --max-bytes are left out (the weight-file targets'
big inputs are mostly this project's own weight bytes; their headers are in the small ones).

    python3 fuzz/pack.py [--max-bytes 16384] [TARGET ...]
"""

import argparse
import os
import struct

ROOT = os.path.dirname(os.path.abspath(__file__))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("targets", nargs="*", help="default: every folder in fuzz/corpus")
    parser.add_argument("--max-bytes", type=int, default=16384)
    args = parser.parse_args()
    corpus = os.path.join(ROOT, "corpus")
    targets = args.targets or sorted(os.listdir(corpus))
    os.makedirs(os.path.join(ROOT, "replay"), exist_ok=True)
    for target in targets:
        folder = os.path.join(corpus, target)
        kept = skipped = 0
        out = os.path.join(ROOT, "replay", f"{target}.corpus")
        with open(out + ".tmp", "wb") as f:
            for name in sorted(os.listdir(folder)):
                with open(os.path.join(folder, name), "rb") as g:
                    data = g.read()
                if len(data) > args.max_bytes:
                    skipped += 1
                    continue
                f.write(struct.pack("<Q", len(data)))
                f.write(data)
                kept += 1
        os.replace(out + ".tmp", out)
        print(f"{target}: {kept} inputs packed, {skipped} over {args.max_bytes} bytes left out")


if __name__ == "__main__":
    main()
