"""Write the floor-map file an app bundles for the bridge's ``"floor_map"`` (desktop side).

    python -m deeplocnet.android_stub.floor_map ../shared/data/ilc2020/site1/F1 --out floor_map.npz
    python -m deeplocnet.android_stub.floor_map map/NAME.yaml --out floor_map.npz     # ROS map_server

SOURCE is a GeoJSON floor folder (``floor_info.json`` + ``geojson_map.json``, read by
``sites.floorplans.floor_map_from_geojson`` at ``--resolution``, default 0.2 m, as the trace
experiments and ``deeplocnet demo`` read it) or a ROS map_server YAML
(``floor_map_from_ros``). The file is ``runtime/floormap_file.py``'s (docs/FORMATS.md,
"Floor-map file"); the phone reads it with numpy alone. Prints one line: what was written.
A bad source prints one line naming the file and field and exits 2. Not bundled: the phone
needs only the file (``sites/`` is desktop code).
"""

from __future__ import annotations

import argparse
import os
import sys

from deeplocnet.runtime.floormap_file import load_floor_map, save_floor_map


def write_floor_map(source: str, out: str, resolution: float = 0.2) -> str:
    """Read ``source`` (a GeoJSON floor folder or a ROS YAML), write ``out``; returns a summary line."""
    from deeplocnet.sites.floorplans import floor_map_from_geojson, floor_map_from_ros

    if os.path.isdir(source):
        fm = floor_map_from_geojson(source, resolution)
        what = f"GeoJSON floor {source} at {resolution:g} m"
    elif source.endswith((".yaml", ".yml")):
        fm = floor_map_from_ros(source)
        what = f"ROS map {source}"
    else:
        raise ValueError(f"{source}: not a floor folder (floor_info.json + geojson_map.json) "
                         "or a ROS map_server .yaml")
    save_floor_map(fm, out, source=what)
    back = load_floor_map(out)   # what the phone will read: the same raster and frame
    h, w = back.shape
    return (f"{out}: {h} x {w} cells at {back.resolution:g} m, origin {back.origin.tolist()}, "
            f"rotation {back.rotation:g} rad, {back.free_fraction:.1%} free, "
            f"{os.path.getsize(out)} bytes (from {what})")


def main(argv: list[str] | None = None) -> int:
    from deeplocnet.cli_support import guarded

    ap = argparse.ArgumentParser(prog="python -m deeplocnet.android_stub.floor_map", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("source", help="GeoJSON floor folder, or a ROS map_server .yaml")
    ap.add_argument("--out", required=True, help="the floor-map file to write (.npz)")
    ap.add_argument("--resolution", type=float, default=0.2, help="metres per cell (GeoJSON; default 0.2)")
    args = ap.parse_args(argv)

    def go() -> int:
        print(write_floor_map(args.source, args.out, args.resolution))
        return 0

    return guarded("python -m deeplocnet.android_stub.floor_map", go)


if __name__ == "__main__":
    sys.exit(main())
