#!/usr/bin/env python3
"""Make the line-of-sight oracle fixture: libtcod's symmetric shadowcasting on gridnav maps.

Usage: python3 scripts/fov_libtcod.py > crates/env/tests/data/fov_libtcod.json
Needs `pip install tcod` and a built xtask (it calls `cargo xtask map --json` for the maps).
The fixture stores the maps themselves, so it stays valid if generation changes.
"""
import json
import random
import subprocess
import sys

import numpy as np
import tcod.constants
import tcod.map

cases = []
rnd = random.Random(2024)
for scenario in ("sweep", "detection"):
    for seed in range(12):
        out = subprocess.run(
            ["cargo", "xtask", "map", "--scenario", scenario, "--seed", str(seed), "--json"],
            check=True, capture_output=True, text=True,
        ).stdout
        m = json.loads(out)
        cells = m["cells"]
        free = [(r, c) for r, row in enumerate(cells) for c, ch in enumerate(row) if ch != "#"]
        for agent in [tuple(m["agent"]), rnd.choice(free)]:
            transparent = np.array([[ch != "#" for ch in row] for row in cells], dtype=bool)
            fov = tcod.map.compute_fov(
                transparent, agent, radius=0, light_walls=True,
                algorithm=tcod.constants.FOV_SYMMETRIC_SHADOWCAST,
            )
            cases.append({
                "cells": cells,
                "agent": list(agent),
                "visible": ["".join("1" if v else "0" for v in row) for row in fov],
            })
json.dump({"source": f"python tcod {tcod.__version__}, FOV_SYMMETRIC_SHADOWCAST, light_walls=True, radius=0",
           "cases": cases}, sys.stdout)
