"""Memory a request needs against what the machine has free: one check, refused before anything is allocated.

Sizes that used to be fixed caps (tiles a side, team ids) are estimates instead: each caller says
what it is about to allocate (``arena 5000 x 5000``), about how many bytes that takes, and what to
do instead; ``require_memory`` compares it with ``MemAvailable`` of /proc/meminfo.
"""

from __future__ import annotations


def available_bytes() -> int | None:
    """The machine's available memory (``MemAvailable`` of /proc/meminfo), or None where it cannot be read."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def format_bytes(n: float) -> str:
    """``n`` bytes as a short figure: '31.0 GiB', '640 MiB', '12 KiB'."""
    for unit, size in (("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if n >= size:
            return f"{n / size:.1f} {unit}" if unit == "GiB" else f"{n / size:.0f} {unit}"
    return f"{int(n)} B"


def require_memory(what: str, need: float, advice: str) -> None:
    """Raises a one-line ValueError when ``need`` bytes for ``what`` exceed the machine's free memory.

    The line names the figure and the limit, then ``advice``: ``arena 5000 x 5000 needs about
    4.7 GiB; this machine has 1.2 GiB free: choose a smaller floor``. Where the free memory cannot
    be read (no /proc/meminfo), nothing is refused.
    """
    free = available_bytes()
    if free is not None and need > free:
        raise ValueError(f"{what} needs about {format_bytes(need)}; this machine has {format_bytes(free)} free: "
                         f"{advice}")


class HeldFrames:
    """A video writer that holds every frame until it is closed (imageio's GIF), with the free memory as its bound.

    Each frame (height x width x 3 bytes) is checked before it is handed on: the one that would take
    the frames held past the memory free when the video began is refused in one line, naming both.
    """

    def __init__(self, writer, advice: str):
        self.writer, self.advice = writer, advice
        self.free, self.held, self.frames = available_bytes(), 0, 0

    def append_data(self, image) -> None:
        """Hands ``image`` (an array) on, or raises ValueError when holding it would pass the free memory."""
        if self.free is not None and self.held + image.nbytes > self.free:
            height, width = image.shape[:2]
            raise ValueError(f"a GIF of {self.frames + 1} frames of {width} x {height} (frames x width x height x 3, "
                             f"held until the file is written) needs about {format_bytes(self.held + image.nbytes)}; "
                             f"this machine had {format_bytes(self.free)} free: {self.advice}")
        self.writer.append_data(image)
        self.held += image.nbytes
        self.frames += 1

    def close(self) -> None:
        """Closes the writer (which writes the file)."""
        self.writer.close()
