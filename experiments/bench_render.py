"""Rendering throughput with each OpenGL backend: frames per second at 640 x 480 (by default).

For every backend (each in a fresh interpreter, since MUJOCO_GL is read once, at import) it
measures
- frame: ``FloorRenderer.frame()`` alone (scene, dirty tiles, overlay, read-back), top and chase camera;
- record: ``render.record`` end to end (physics, policies, frames, H.264 encoding), top camera.

    python experiments/bench_render.py [--size 640x480] [--arena 10x10] [--robots 2] [--steps 40]

Wall-clock figures depend on what else runs on the machine; the load average is printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def measure(size: str, arena: str, robots: int, steps: int, frames: int) -> dict:
    """This interpreter's figures, with the backend MUJOCO_GL names."""
    from swarm_clean import ArenaSpec, make_env
    from swarm_clean.analysis import render
    from swarm_clean.analysis.registry import load_team
    from swarm_clean.maps.arena import parse_grid_arg

    width, height = render.parse_size(size)
    rows, cols = parse_grid_arg(arena)
    env = make_env(ArenaSpec(rows=rows, cols=cols), robots, seed=0, max_steps=steps)
    env.reset()
    result = {"backend": os.environ.get("MUJOCO_GL")}
    for camera in ("top", "robot:0"):
        with render.FloorRenderer(env, (width, height), camera) as renderer:
            renderer.frame()
            start = time.perf_counter()
            for _ in range(frames):
                renderer.frame()
            result[f"frame {camera}"] = frames / (time.perf_counter() - start)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        recording = render.record(env, load_team("grassfire", env.n_robots), os.path.join(folder, "bench.mp4"), size=(width, height),
                                  progress=False)
        result["record top"] = recording.frames / (time.perf_counter() - start)
        result["frames"] = recording.frames
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--arena", default="10x10", help="ROWSxCOLS, reference dirt and obstacles (default 10x10)")
    parser.add_argument("--robots", type=int, default=2)
    parser.add_argument("--steps", type=int, default=40, help="steps of the recorded episode (default 40)")
    parser.add_argument("--frames", type=int, default=100, help="frames per camera for the frame figure")
    parser.add_argument("--backend", help=argparse.SUPPRESS)  # set in the child interpreter
    args = parser.parse_args()
    if args.backend:
        print(json.dumps(measure(args.size, args.arena, args.robots, args.steps, args.frames)))
        return
    print(f"{args.size}, {args.robots} robots, {args.arena} arena, {os.cpu_count()} CPU(s), "
          f"load average {os.getloadavg()[0]:.1f} at the start")
    print(f"{'backend':8} {'frame top':>10} {'frame chase':>12} {'record top':>11}   (frames/s)")
    for backend in ("egl", "osmesa"):
        environ = dict(os.environ, MUJOCO_GL=backend)
        environ.pop("PYOPENGL_PLATFORM", None)
        child = subprocess.run([sys.executable, __file__, "--backend", backend, "--size", args.size,
                                "--arena", args.arena, "--robots", str(args.robots), "--steps", str(args.steps),
                                "--frames", str(args.frames)], env=environ, capture_output=True, text=True)
        if child.returncode != 0:
            print(f"{backend:8} failed: {child.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(child.stdout.strip().splitlines()[-1])
        print(f"{backend:8} {r['frame top']:10.1f} {r['frame robot:0']:12.1f} {r['record top']:11.1f}"
              f"   ({r['frames']} frames recorded)")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
