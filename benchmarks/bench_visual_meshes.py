"""Cost of the G1's visual meshes: first conversion (empty cache) against a cache hit.

Each repetition builds the G1 into a MultibodyPlant + SceneGraph (``add_robot_model``) in a
fresh process, first with an empty mesh cache (35 STL read, decimated to the robot file's
``visual_mesh_faces``, written as OBJ), then again on the filled cache (the content hashes
and the parse only). Prints median and p99 [s] of each and their ratio, plus the cache's
size on disk.

    python benchmarks/bench_visual_meshes.py [--reps 5] [--robot g1]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CHILD = """
import time
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder
from fallctl.model.robot_file import load_robot
from fallctl.plant.robot_model import add_robot_model
robot = load_robot({robot!r})
plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.001)
t = time.perf_counter()
add_robot_model(plant, robot)
print(time.perf_counter() - t)
"""


def build_time(robot: str, cache: Path) -> float:
    """Seconds of ``add_robot_model`` in a new process with the mesh cache ``cache``."""
    env = dict(os.environ, FALLCTL_MESH_CACHE=str(cache))
    out = subprocess.run(
        [sys.executable, "-c", CHILD.format(robot=robot)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return float(out.stdout.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--robot", default="g1")
    args = parser.parse_args()
    cold, warm, size = [], [], 0
    for _ in range(args.reps):
        with tempfile.TemporaryDirectory(prefix="fallctl_meshes_") as tmp:
            cache = Path(tmp) / "meshes"
            cold.append(build_time(args.robot, cache))
            warm.append(build_time(args.robot, cache))
            size = sum(p.stat().st_size for p in cache.glob("*.obj")) if cache.is_dir() else 0
    for name, t in (("empty cache (conversion)", cold), ("cache hit", warm)):
        print(
            f"{args.robot} add_robot_model, {name}: median {np.median(t):.3f} s, "
            f"p99 {np.percentile(t, 99):.3f} s over {len(t)}"
        )
    print(f"ratio empty / hit (medians): {np.median(cold) / np.median(warm):.1f}")
    print(f"cache on disk: {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
