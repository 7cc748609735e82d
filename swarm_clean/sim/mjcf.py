"""The MJCF of a world: the arena's floor, walls, obstacles and bases, and the e-pucks attached to it.

The e-puck's own model is hand-written (``assets/mjcf/epuck.xml``); the arena is generated from an
``ArenaLayout``. Dimensions of the robot come from ``swarm_clean.core.epuck``.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import numpy as np
from dm_control import mjcf

from swarm_clean.core.memory import require_memory
from swarm_clean.maps.arena import ArenaLayout, estimated_bytes
from swarm_clean.maps.floorplan import merged_rectangles

OBSTACLE_HEIGHT = 0.04  # m, the reference's 0.2 x 0.2 x 0.04 m red boxes
WALL_HEIGHT = 0.08  # m
WALL_THICKNESS = 0.02  # m
PHYSICS_TIMESTEP = 0.01  # s
ROBOT_COLORS = (
    (0.20, 0.45, 0.90, 1), (0.95, 0.60, 0.10, 1), (0.20, 0.70, 0.30, 1), (0.60, 0.30, 0.80, 1),
    (0.10, 0.75, 0.80, 1), (0.90, 0.40, 0.65, 1), (0.55, 0.45, 0.25, 1), (0.45, 0.60, 0.10, 1),
    (0.30, 0.30, 0.60, 1), (0.80, 0.75, 0.15, 1),
)


def robot_color(i: int) -> tuple[float, float, float, float]:
    """The colour of robot ``i`` (the same in every render)."""
    return ROBOT_COLORS[i % len(ROBOT_COLORS)]


def assets_dir() -> Path:
    """Returns the folder holding the hand-written MJCF files, installed or in the source tree."""
    try:
        installed = Path(str(importlib.resources.files("swarm_clean.assets"))) / "mjcf"
        if (installed / "epuck.xml").is_file():
            return installed
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[2] / "assets" / "mjcf"


def epuck_model(name: str = "epuck", rgba=None) -> mjcf.RootElement:
    """Returns a fresh e-puck MJCF model, ready to attach to an arena."""
    model = mjcf.from_path(str(assets_dir() / "epuck.xml"))
    model.model = name
    if rgba is not None:
        model.find("geom", "shell").rgba = rgba
    return model


def build_mjcf(layout: ArenaLayout, n_robots: int = 0, *, tile_geoms: bool = False) -> mjcf.RootElement:
    """Generates the arena MJCF with ``n_robots`` e-pucks attached by free joints.

    The floor is one plane whose texture outlines each tile; dirt is state, not geometry,
    so the IR rays and the collision pass never test hundreds of tile geoms. ``tile_geoms=True``
    adds flat visual-only tiles (dirty dark, clean light) for viewing the file in other tools.
    """
    spec = layout.spec
    if tile_geoms:
        require_memory(f"the MJCF of arena {spec.cols} x {spec.rows} with a geom per tile",
                       estimated_bytes(spec, tile_geoms=True), "choose a smaller floor")
    w, h = layout.size
    ts = spec.tile_size
    root = mjcf.RootElement(model=f"swarm_clean_{spec.cols}x{spec.rows}")
    root.option.timestep = PHYSICS_TIMESTEP
    root.option.integrator = "implicitfast"
    root.visual.__getattr__("global").offwidth = 1280
    root.visual.__getattr__("global").offheight = 960
    root.visual.headlight.ambient = (0.45, 0.45, 0.45)
    root.visual.headlight.diffuse = (0.6, 0.6, 0.6)
    root.visual.quality.shadowsize = 0

    root.asset.add("texture", name="tiles", type="2d", builtin="flat", width=64, height=64,
                   rgb1=(0.93, 0.93, 0.93), rgb2=(0.93, 0.93, 0.93), mark="edge", markrgb=(0.62, 0.62, 0.62))
    root.asset.add("material", name="floor", texture="tiles", texrepeat=(spec.cols, spec.rows))  # one per tile
    root.asset.add("material", name="wall", rgba=(0.55, 0.55, 0.6, 1))
    root.asset.add("material", name="obstacle", rgba=(0.85, 0.1, 0.1, 1))

    wb = root.worldbody
    wb.add("light", name="sun", pos=(0, 0, 3), dir=(0, 0, -1), directional=True, diffuse=(0.5, 0.5, 0.5))
    wb.add("geom", name="floor", type="plane", size=(w / 2, h / 2, 0.05), material="floor",
           contype=1, conaffinity=0, condim=3, friction=(1.0, 0.005, 0.0001))
    half_t = WALL_THICKNESS / 2
    for name, pos, size in (
        ("wall_south", (0, -h / 2 - half_t, WALL_HEIGHT / 2), (w / 2 + WALL_THICKNESS, half_t, WALL_HEIGHT / 2)),
        ("wall_north", (0, h / 2 + half_t, WALL_HEIGHT / 2), (w / 2 + WALL_THICKNESS, half_t, WALL_HEIGHT / 2)),
        ("wall_west", (-w / 2 - half_t, 0, WALL_HEIGHT / 2), (half_t, h / 2, WALL_HEIGHT / 2)),
        ("wall_east", (w / 2 + half_t, 0, WALL_HEIGHT / 2), (half_t, h / 2, WALL_HEIGHT / 2)),
    ):
        wb.add("geom", name=name, type="box", pos=pos, size=size, material="wall", contype=0, conaffinity=2)
    for ix, iy in sorted(layout.obstacles):
        x, y = layout.tile_center(ix, iy)
        wb.add("geom", name=f"obstacle_{ix}_{iy}", type="box", pos=(x, y, OBSTACLE_HEIGHT / 2),
               size=(ts / 2, ts / 2, OBSTACLE_HEIGHT / 2), material="obstacle", contype=0, conaffinity=2)
    _add_map_geoms(wb, layout)
    if tile_geoms:
        dirt = layout.dirt_mask()
        for ix in range(spec.cols):
            for iy in range(spec.rows):
                if (ix, iy) in layout.blocked:
                    continue
                x, y = layout.tile_center(ix, iy)
                rgba = (0.08, 0.08, 0.08, 1) if dirt[ix, iy] else (0.97, 0.97, 0.97, 1)
                wb.add("geom", name=f"tile_{ix}_{iy}", type="box", pos=(x, y, 0.0005),
                       size=(ts * 0.48, ts * 0.48, 0.0005), rgba=rgba, contype=0, conaffinity=0, group=2)

    # A top-down camera that frames the whole floor (4:3 frames; fovy is vertical).
    fovy = 45.0
    half_extent = max(h / 2, (w / 2) * 3 / 4) * 1.08
    wb.add("camera", name="top", pos=(0, 0, half_extent / np.tan(np.radians(fovy / 2))), fovy=fovy)

    free = layout.free_tiles()
    for i in range(n_robots):
        robot = epuck_model(f"epuck_{i}", rgba=robot_color(i))
        x, y = layout.tile_center(*free[i % len(free)])
        frame = root.attach(robot)
        frame.pos = (x, y, 0.0)
        frame.add("freejoint", name="root")
    return root


def _add_map_geoms(worldbody, layout: ArenaLayout) -> None:
    """Walls as merged full-height boxes; outside and base tiles as flat visual-only boxes."""
    ts = layout.spec.tile_size
    w, h = layout.size

    def box(ix0, iy0, ix1, iy1, z_half):
        centre = ((ix0 + ix1) * ts / 2 - w / 2, (iy0 + iy1) * ts / 2 - h / 2, z_half)
        return centre, ((ix1 - ix0) * ts / 2, (iy1 - iy0) * ts / 2, z_half)

    for k, rect in enumerate(merged_rectangles(layout.wall_mask())):
        pos, size = box(*rect, WALL_HEIGHT / 2)
        worldbody.add("geom", name=f"wall_map_{k}", type="box", pos=pos, size=size, material="wall",
                      contype=0, conaffinity=2)
    outside = np.zeros(layout.shape, dtype=bool)
    for t in layout.outside:
        outside[t] = True
    for k, rect in enumerate(merged_rectangles(outside)):
        pos, size = box(*rect, 0.001)
        worldbody.add("geom", name=f"outside_{k}", type="box", pos=pos, size=size, rgba=(0.25, 0.25, 0.28, 1),
                      contype=0, conaffinity=0)
    for k, (ix, iy) in enumerate(layout.bases):
        pos, size = box(ix, iy, ix + 1, iy + 1, 0.001)
        worldbody.add("geom", name=f"base_{k}", type="box", pos=pos, size=(size[0] * 0.9, size[1] * 0.9, size[2]),
                      rgba=(0.95, 0.85, 0.2, 1), contype=0, conaffinity=0)
