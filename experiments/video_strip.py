"""A strip of evenly spaced frames from a video (e.g. one written by ``swarm-clean render``), as one PNG.

    python experiments/video_strip.py VIDEO.mp4 OUT.png --frames 4 --width 320
"""

from __future__ import annotations

import argparse
import sys

import imageio.v3 as iio
import numpy as np
from PIL import Image


def strip(video: str, out: str, frames: int = 4, width: int = 320) -> tuple[int, int]:
    """Writes ``frames`` frames (first to last, evenly spaced, each ``width`` px wide) side by side; returns the PNG's size."""
    every = iio.imread(video, index=None)
    picks = np.linspace(0, len(every) - 1, frames).round().astype(int)
    tiles = []
    for k in picks:
        image = Image.fromarray(every[k])
        tiles.append(image.resize((width, round(image.height * width / image.width)), Image.LANCZOS))
    sheet = Image.new("RGB", (width * frames + 4 * (frames - 1), tiles[0].height), "white")
    for i, tile in enumerate(tiles):
        sheet.paste(tile, (i * (width + 4), 0))
    sheet.save(out, optimize=True)
    return sheet.size


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("video")
    parser.add_argument("out")
    parser.add_argument("--frames", type=int, default=4)
    parser.add_argument("--width", type=int, default=320)
    args = parser.parse_args(argv)
    print("wrote", args.out, strip(args.video, args.out, args.frames, args.width))
    return 0


if __name__ == "__main__":
    sys.exit(main())
