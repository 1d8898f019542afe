"""Map files: dungeon-nav PNG, ROS map_server YAML + PGM/PNG, and NumPy ``.npy`` / ``.npz``.

Images go through the C++ core (OpenCV ``imread`` / ``imwrite``), so no opencv-python is needed.
Every problem with a file raises ``MapFileError`` (a ``ValueError``) whose message names the file and the problem;
a missing file raises ``FileNotFoundError``.

ROS map_server semantics (nav2 ``map_io``, which matches ROS 1 ``map_server`` for trinary maps):

- The image's top row is the map's highest row: grid row ``r`` is image row ``H - 1 - r`` (vertical flip), and
  ``origin`` is the lower-left corner of grid cell ``(0, 0)``.
- ``shade`` = mean of the R, G, B values / 255 (with an alpha channel, trinary mode averages in ``255 - alpha``,
  as nav2 does). ``occ = shade`` when ``negate`` else ``1 - shade``.
- ``mode: trinary`` (default): ``occ > occupied_thresh`` -> 100, ``occ < free_thresh`` -> 0, else -1.
- ``mode: scale``: a non-opaque pixel -> -1; else as trinary outside the thresholds, and in between
  ``rint(100 * (occ - free_thresh) / (occupied_thresh - free_thresh))``.
- ``mode: raw``: the value is the grey level itself (``round(255 * shade)``) when it lies in 0..100, else -1;
  ``negate`` does not apply.
- Writing (map_saver semantics): trinary writes 254 for free (``0 <= v < 25``), 0 for occupied (``v >= 65``) and 205
  otherwise, with ``free_thresh: 0.196`` and ``occupied_thresh: 0.65`` so that the file reads back to the same
  grid; raw writes the value itself (unknown as 255). Scale mode can be read but is not written.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from pathlib import Path

import numpy as np

from macronav import _core, core
from macronav._atomic import atomic_write_text
from macronav.maps.gridmap import DUNGEON_RESOLUTION, GridMap

__all__ = [
    "MapFileError",
    "read_map",
    "write_map",
    "read_dungeon",
    "write_dungeon",
    "read_map_server",
    "write_map_server",
    "dungeon_root",
]


class MapFileError(ValueError):
    """A map file that is corrupt, truncated, wrongly coloured or inconsistent (the message names the file)."""


# dungeon-nav palette (README of the data set).
DUNGEON_WALL = (127, 127, 127)
DUNGEON_FLOOR = (195, 195, 195)
DUNGEON_START = (255, 217, 0)
DUNGEON_GOAL = (238, 22, 31)
_COLOUR_TOLERANCE = 12  # max per-channel difference from a palette colour
_MARKER_HALO = 3  # off-palette pixels this close (px) to a marker block are its anti-aliasing
_MARKER_MAX_SIDE = 24  # a marker block is 16 x 16 px; anything larger means several markers


def dungeon_root() -> Path | None:
    """The dungeon-nav folder: ``$MACRONAV_DUNGEON_ROOT``, else ``shared/datasets/dungeon-nav`` searched upward
    from this package and from the current directory; ``None`` when absent."""
    env = os.environ.get("MACRONAV_DUNGEON_ROOT")
    if env:
        return Path(env) if Path(env).is_dir() else None
    starts = [Path(__file__).resolve(), Path.cwd().resolve()]
    for start in starts:
        for parent in [start, *start.parents]:
            cand = parent / "shared" / "datasets" / "dungeon-nav"
            if (cand / "test").is_dir():
                return cand
    return None


# Largest map YAML accepted (bytes); a map_server YAML is a few hundred bytes.
MAX_YAML_BYTES = 1 << 20
# Largest grid a .npy / .npz map may hold (cells), as for images (the core's kMaxImagePixels).
MAX_GRID_CELLS = 1 << 28


def _read_image(path: Path) -> np.ndarray:
    try:
        return _core.read_image(str(path))
    except FileNotFoundError:
        raise
    except (ValueError, RuntimeError) as e:
        raise MapFileError(str(e) if str(path) in str(e) else f"{path}: {e}") from None


def require_regular_file(path: Path, max_bytes: int | None = None) -> None:
    """FileNotFoundError when ``path`` is missing; MapFileError (a ValueError) naming it for a directory, FIFO or
    device (reading one would block or never end), or a file over ``max_bytes``. Used for every file from a user
    that is not a checkpoint (those have ``models.checkpoint.check_checkpoint_file``, which needs torch)."""
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except OSError as e:
        raise MapFileError(f"{path}: cannot read ({e.strerror or e})") from None
    import stat  # noqa: PLC0415

    if stat.S_ISDIR(st.st_mode):
        raise MapFileError(f"{path}: is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise MapFileError(f"{path}: not a regular file (FIFO, socket or device)")
    if max_bytes is not None and st.st_size > max_bytes:
        raise MapFileError(f"{path}: file of {st.st_size} bytes exceeds the limit of {max_bytes} bytes")


def _safe_yaml(text: str, path: Path, what: str = "map file"):
    """``yaml.safe_load`` without aliases: a few hundred bytes of nested aliases ("billion laughs") would
    otherwise expand to billions of nodes; map and parameter files never need them."""
    import yaml  # noqa: PLC0415

    class NoAliasLoader(yaml.SafeLoader):
        def compose_node(self, parent, index):  # noqa: ANN001, ANN202
            if self.check_event(yaml.events.AliasEvent):
                event = self.peek_event()
                raise MapFileError(f"{path}: YAML aliases (*{event.anchor}, line {event.start_mark.line + 1}) are "
                                   f"not allowed in a {what}")
            return super().compose_node(parent, index)

    try:
        return yaml.load(text, Loader=NoAliasLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        raise MapFileError(f"{path}: invalid YAML ({' '.join(str(e).split())})") from None
    except RecursionError:
        raise MapFileError(f"{path}: YAML nested too deeply for a {what}") from None


def _write_image(path: Path, image: np.ndarray) -> None:
    try:
        _core.write_image(str(path), np.ascontiguousarray(image))
    except ValueError as e:
        raise MapFileError(str(e)) from None


# ---------------------------------------------------------------------------------------------- dungeon-nav PNG


def read_dungeon(path, require_markers: bool = True) -> tuple[GridMap, np.ndarray | None, np.ndarray | None]:
    """Reads a dungeon-nav PNG.

    Returns ``(GridMap, start_xy, goal_xy)``: the grid keeps the image orientation (grid row = image row, 0.2 m/cell,
    origin (0, 0)); walls/outside are 100, floor and both markers 0. ``start_xy`` and ``goal_xy`` are float64 ``(2,)``
    marker-block centres in cell units. Raises MapFileError for off-palette pixels (other than the anti-aliased rim
    of a marker), a missing (unless ``require_markers`` is False: that marker is then None, as in the maps
    ``macronav maps generate`` writes) or repeated marker, or an unreadable image.
    """
    path = Path(path)
    img = _read_image(path)
    if img.ndim == 3 and img.shape[2] == 4:
        if np.any(img[..., 3] != 255):
            raise MapFileError(f"{path}: dungeon-nav maps are opaque RGB, found transparent pixels")
        img = img[..., :3]
    if img.ndim != 3 or img.shape[2] != 3:
        raise MapFileError(f"{path}: expected an RGB image, got shape {img.shape}")
    palette = np.array([DUNGEON_WALL, DUNGEON_FLOOR, DUNGEON_START, DUNGEON_GOAL], dtype=np.int16)
    # Exact palette colours first (nearly every pixel), then the few others by tolerance.
    key = (img[..., 0].astype(np.int32) << 16) | (img[..., 1].astype(np.int32) << 8) | img[..., 2]
    cls = np.full(key.shape, -1, dtype=np.int8)
    for index, (r, g, b) in enumerate(palette.tolist()):
        cls[key == ((r << 16) | (g << 8) | b)] = index
    ys, xs = np.nonzero(cls < 0)
    if ys.size:
        dist = np.abs(img[ys, xs].astype(np.int16)[:, None, :] - palette[None]).max(axis=-1)
        near = dist.min(axis=-1) <= _COLOUR_TOLERANCE
        cls[ys[near], xs[near]] = dist.argmin(axis=-1)[near]
    known = cls >= 0

    def block(index: int, name: str) -> tuple[np.ndarray | None, tuple[int, int, int, int] | None]:
        ys, xs = np.nonzero(known & (cls == index))
        if ys.size == 0:
            if not require_markers:
                return None, None
            raise MapFileError(f"{path}: no {name} marker (colour {tuple(int(v) for v in palette[index])}) found")
        y0, y1, x0, x1 = int(ys.min()), int(ys.max()), int(xs.min()), int(xs.max())
        if y1 - y0 + 1 > _MARKER_MAX_SIDE or x1 - x0 + 1 > _MARKER_MAX_SIDE:
            raise MapFileError(
                f"{path}: {name} marker pixels span {x1 - x0 + 1} x {y1 - y0 + 1} px (expected one 16 x 16 block)"
            )
        centre = np.array([(x0 + x1 + 1) / 2.0, (y0 + y1 + 1) / 2.0], dtype=np.float64)
        return centre, (y0, y1, x0, x1)

    start, sbox = block(2, "start")
    goal, gbox = block(3, "goal")
    unknown = ~known
    for y0, y1, x0, x1 in (box for box in (sbox, gbox) if box is not None):  # a marker's anti-aliased rim is floor
        h = _MARKER_HALO
        unknown[max(0, y0 - h) : y1 + h + 1, max(0, x0 - h) : x1 + h + 1] = False
    if unknown.any():
        ys, xs = np.nonzero(unknown)
        y, x = int(ys[0]), int(xs[0])
        raise MapFileError(
            f"{path}: {ys.size} pixels have colours outside the dungeon-nav palette, first at row {y}, col {x}: "
            f"RGB {tuple(int(v) for v in img[y, x])}"
        )
    grid = np.where(known & (cls == 0), np.int8(100), np.int8(0)).astype(np.int8)
    for name, p in (("start", start), ("goal", goal)):
        if p is not None and grid[int(p[1]), int(p[0])] != 0:
            raise MapFileError(f"{path}: the {name} marker does not lie on free floor")
    return GridMap(np.ascontiguousarray(grid), DUNGEON_RESOLUTION, (0.0, 0.0)), start, goal


def write_dungeon(path, gridmap: GridMap, start_xy=None, goal_xy=None) -> None:
    """Writes a dungeon-nav style RGB PNG: occupied and unknown cells grey (127), free light (195), and 16 x 16
    start/goal blocks centred on the given cell-unit points (optional)."""
    g = gridmap.grid
    img = np.empty(g.shape + (3,), dtype=np.uint8)
    free = core.free_mask(g)
    img[free] = DUNGEON_FLOOR
    img[~free] = DUNGEON_WALL
    for p, colour in ((start_xy, DUNGEON_START), (goal_xy, DUNGEON_GOAL)):
        if p is None:
            continue
        x, y = (int(round(float(v))) for v in p)
        img[max(0, y - 8) : y + 8, max(0, x - 8) : x + 8] = colour
    _write_image(Path(path), img)


# --------------------------------------------------------------------------------------------- ROS map_server

_MAP_SERVER_MODES = ("trinary", "scale", "raw")


def _finite_float(v) -> float | None:
    """``float(v)`` for a finite real number (not bool); None otherwise, also for ints too large for a float."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        f = float(v)
    except OverflowError:  # a 400-digit integer
        return None
    return f if math.isfinite(f) else None


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:40] + f"... ({len(text)} characters)"


def _yaml_number(meta: dict, key: str, path: Path, default=None) -> float:
    if key not in meta:
        if default is None:
            raise MapFileError(f"{path}: missing required key '{key}'")
        return float(default)
    v = _finite_float(meta[key])
    if v is None:
        raise MapFileError(f"{path}: '{key}' must be a finite number, got {_short(meta[key])}")
    return v


def read_yaml_file(path, what: str = "map file"):
    """The YAML document of ``path``, a regular file of at most MAX_YAML_BYTES, read without aliases (used for map
    files and the ROS node's parameter file). FileNotFoundError when missing, MapFileError (a ValueError) naming the
    file otherwise: a directory, FIFO or device, too large, not UTF-8, invalid YAML."""
    path = Path(path)
    require_regular_file(path, MAX_YAML_BYTES)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise MapFileError(f"{path}: cannot read YAML ({e})") from None
    return _safe_yaml(text, path, what)


def read_json_file(path, max_bytes: int):
    """The JSON document of ``path``, a regular file of at most ``max_bytes`` (manifests, progress files, configs
    that a stranger may have written). FileNotFoundError when missing, MapFileError (a ValueError) naming the file
    otherwise: a directory, FIFO or device, too large, not UTF-8, not JSON, nested absurdly deep."""
    path = Path(path)
    require_regular_file(path, max_bytes)
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as err:
        raise MapFileError(f"{path}: not valid JSON ({' '.join(str(err).split())[:200]})") from None


def is_plain_file_name(name) -> bool:
    """Whether ``name``, a file name listed inside a folder's manifest, names a file of that folder: a non-empty
    string with no directory part (``../x``, ``/etc/passwd`` and ``..`` are not)."""
    return isinstance(name, str) and name not in ("", ".", "..") and Path(name).name == name


def read_map_server(path) -> GridMap:
    """Reads a ROS map_server map: the YAML file and the image it names (see the module docstring)."""
    path = Path(path)
    meta = read_yaml_file(path)
    if not isinstance(meta, dict):
        raise MapFileError(f"{path}: expected a YAML mapping with keys image, resolution, origin, ...")
    if not isinstance(meta.get("image"), str) or not meta["image"]:
        raise MapFileError(f"{path}: missing or invalid 'image' (the image file name)")
    resolution = _yaml_number(meta, "resolution", path)
    if resolution <= 0:
        raise MapFileError(f"{path}: 'resolution' must be positive, got {resolution}")
    origin = meta.get("origin")
    if (
        not isinstance(origin, (list, tuple))
        or len(origin) not in (2, 3)
        or not all(_finite_float(v) is not None for v in origin)
    ):
        raise MapFileError(f"{path}: 'origin' must be [x, y, yaw] finite numbers, got {_short(origin)}")
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise MapFileError(f"{path}: 'negate' must be 0 or 1, got {_short(negate)}")
    occ_th = _yaml_number(meta, "occupied_thresh", path, 0.65)
    free_th = _yaml_number(meta, "free_thresh", path, 0.196)
    if not (0.0 <= free_th <= occ_th <= 1.0):
        raise MapFileError(
            f"{path}: thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1, got {free_th}, {occ_th}"
        )
    mode = str(meta.get("mode", "trinary")).lower()
    if mode not in _MAP_SERVER_MODES:
        raise MapFileError(f"{path}: 'mode' must be one of {', '.join(_MAP_SERVER_MODES)}, got {_short(meta['mode'])}")
    image_path = Path(meta["image"])
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    img = _read_image(image_path)
    grid = image_to_occupancy(img, bool(negate), occ_th, free_th, mode)
    yaw = float(origin[2]) if len(origin) == 3 else 0.0
    return GridMap(grid, resolution, (float(origin[0]), float(origin[1])), yaw)


def image_to_occupancy(img: np.ndarray, negate: bool, occupied_thresh: float, free_thresh: float,
                       mode: str = "trinary") -> np.ndarray:
    """map_server pixel rule: uint8 image ``(H, W)`` / ``(H, W, 3|4)`` -> int8 grid ``(H, W)``, vertically flipped."""
    if img.ndim == 2:
        rgb, alpha = img[..., None].astype(np.float64), None
    else:
        rgb = img[..., :3].astype(np.float64) if img.shape[2] >= 3 else img[..., :1].astype(np.float64)
        alpha = img[..., 3].astype(np.float64) if img.shape[2] == 4 else None
    channels = [rgb[..., k] for k in range(rgb.shape[-1])]
    if mode == "trinary" and alpha is not None:
        channels.append(255.0 - alpha)
    shade = np.sum(channels, axis=0) / len(channels) / 255.0
    grid = np.full(shade.shape, -1, dtype=np.int8)
    if mode == "raw":
        level = np.round(shade * 255.0)
        ok = (level >= 0) & (level <= 100)
        grid[ok] = level[ok].astype(np.int8)
    else:
        occ = shade if negate else 1.0 - shade
        if mode == "scale":
            span = max(occupied_thresh - free_thresh, 1e-12)
            mid = np.rint((occ - free_thresh) / span * 100.0)
            grid = np.clip(mid, 0, 100).astype(np.int8)
            if alpha is not None:
                grid[alpha != 255] = -1
            opaque = np.ones_like(occ, dtype=bool) if alpha is None else alpha == 255
            grid[(occ > occupied_thresh) & opaque] = 100
            grid[(occ < free_thresh) & opaque] = 0
        else:
            grid[occ > occupied_thresh] = 100
            grid[occ < free_thresh] = 0
    return np.ascontiguousarray(grid[::-1])


def write_map_server(gridmap: GridMap, path, image_format: str = "pgm", mode: str = "trinary") -> Path:
    """Writes ``path`` (YAML) and its image (same stem, ``image_format`` 'pgm' or 'png'); returns the image path.

    ``mode='trinary'``: free 254, occupied 0, anything else 205. ``mode='raw'``: the int8 value as the grey level
    (unknown -> 255), lossless for values -1..100.
    """
    import yaml  # noqa: PLC0415

    path = Path(path)
    if image_format not in ("pgm", "png"):
        raise ValueError(f"image_format: expected 'pgm' or 'png', got {image_format!r}")
    if mode not in ("trinary", "raw"):
        raise ValueError(f"mode: expected 'trinary' or 'raw' (scale is read-only), got {mode!r}")
    g = gridmap.grid[::-1]  # image top row = highest y
    if mode == "trinary":
        img = np.full(g.shape, 205, dtype=np.uint8)
        img[core.free_mask(g)] = 254
        img[core.occupied_mask(g)] = 0
        free_th, occ_th = 0.196, 0.65
    else:
        if np.any((g < -1) | (g > 100)):
            raise ValueError("gridmap: raw mode stores values -1..100 only")
        img = np.where(g < 0, 255, g).astype(np.uint8)
        free_th, occ_th = 0.196, 0.65
    image_path = path.with_suffix("." + image_format)
    _write_image(image_path, img)
    meta = {
        "image": image_path.name,
        "mode": mode,
        "resolution": float(gridmap.resolution),
        "origin": [float(gridmap.origin[0]), float(gridmap.origin[1]), float(gridmap.origin_yaw)],
        "negate": 0,
        "occupied_thresh": occ_th,
        "free_thresh": free_th,
    }
    try:
        atomic_write_text(path, yaml.safe_dump(meta, sort_keys=False))
    except OSError as e:
        raise MapFileError(f"{path}: cannot write ({e})") from None
    return image_path


# ------------------------------------------------------------------------------------------------ numpy files


def _check_grid_array(grid, path: Path) -> np.ndarray:
    if not isinstance(grid, np.ndarray) or grid.dtype != np.int8 or grid.ndim != 2 or grid.size == 0:
        desc = f"dtype {grid.dtype}, shape {grid.shape}" if isinstance(grid, np.ndarray) else type(grid).__name__
        raise MapFileError(f"{path}: expected a non-empty int8 (H, W) grid, got {desc}")
    return np.ascontiguousarray(grid)


def read_npy_header(f, path, error: type[ValueError] = ValueError) -> tuple[tuple[int, ...], np.dtype, int]:
    """The ``(shape, dtype, nbytes)`` a .npy header in the open binary stream ``f`` declares, read from the header
    alone (at most 64 KiB), so a caller can refuse a file before numpy allocates what it asks for; ``f`` is left at
    the start of the data. ``error`` (a ValueError) naming ``path`` for a corrupt or truncated header."""
    fmt = np.lib.format
    try:
        version = fmt.read_magic(f)
        read_header = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
        shape, _, dtype = read_header(f, max_header_size=1 << 16)
    except (ValueError, OSError, EOFError, SyntaxError, TypeError) as e:
        raise error(f"{path}: corrupt or truncated .npy header ({e})") from None
    if any(n < 0 for n in shape):  # numpy's header reader lets them through
        raise error(f"{path}: corrupt .npy header (negative dimension in shape {shape})")
    return tuple(int(n) for n in shape), dtype, int(np.prod(shape, dtype=object)) * dtype.itemsize


def _check_npy_header(f, path: Path, available: int) -> None:
    """Reads a .npy header from ``f`` and refuses, before any allocation, a grid that is not int8 (H, W), holds more
    than MAX_GRID_CELLS cells or more bytes than the file (or zip member) has: ``available`` bytes."""
    shape, dtype, cells = read_npy_header(f, path, MapFileError)
    if dtype != np.int8 or len(shape) != 2:
        raise MapFileError(f"{path}: expected a non-empty int8 (H, W) grid, got dtype {dtype}, shape {shape}")
    if cells > MAX_GRID_CELLS:
        raise MapFileError(f"{path}: grid shape {shape} has more than {MAX_GRID_CELLS} cells")
    if cells > available:
        raise MapFileError(f"{path}: header declares shape {shape} ({cells} bytes) but the file holds only "
                           f"{available} bytes: truncated or corrupt")


def _read_npy(path: Path) -> GridMap:
    require_regular_file(path)
    try:
        with open(path, "rb") as f:
            _check_npy_header(f, path, path.stat().st_size)
        grid = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except MapFileError:
        raise
    except (ValueError, OSError, EOFError, MemoryError) as e:
        raise MapFileError(f"{path}: corrupt or truncated .npy file ({type(e).__name__}: {e})") from None
    return GridMap(_check_grid_array(grid, path))


def _read_npz(path: Path) -> GridMap:
    require_regular_file(path)
    try:
        with zipfile.ZipFile(path) as archive:  # check every member's header before numpy allocates anything
            for info in archive.infolist():
                if info.filename.endswith(".npy"):
                    with archive.open(info) as member:
                        if info.filename == "grid.npy":
                            _check_npy_header(member, path, info.file_size)
                        elif info.file_size > 1 << 16:
                            raise MapFileError(f"{path}: array {info.filename[:-4]!r} is too large "
                                               f"({info.file_size} bytes); a map's metadata is a few numbers")
        with np.load(path, allow_pickle=False) as z:
            if "grid" not in z.files:
                raise MapFileError(f"{path}: missing array 'grid' (found {', '.join(z.files) or 'none'})")
            grid = _check_grid_array(z["grid"], path)
            res = float(z["resolution"]) if "resolution" in z.files else DUNGEON_RESOLUTION
            origin = tuple(float(v) for v in z["origin"]) if "origin" in z.files else (0.0, 0.0)
            yaw = float(z["origin_yaw"]) if "origin_yaw" in z.files else 0.0
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except MapFileError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, TypeError, MemoryError, KeyError) as e:
        raise MapFileError(f"{path}: corrupt or truncated .npz file ({e})") from None
    try:
        return GridMap(grid, res, origin, yaw)
    except ValueError as e:
        raise MapFileError(f"{path}: {e}") from None


# ----------------------------------------------------------------------------------------------------- dispatch


def read_map(path) -> GridMap:
    """Reads a map by extension: ``.yaml``/``.yml`` (map_server), ``.png`` (dungeon-nav colours, markers dropped;
    use read_dungeon for them), ``.npy`` (the grid alone, 0.2 m/cell, origin (0, 0)), ``.npz`` (arrays ``grid``,
    optional ``resolution``, ``origin``, ``origin_yaw``)."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext in (".yaml", ".yml"):
        return read_map_server(path)
    if ext == ".png":
        return read_dungeon(path, require_markers=False)[0]
    if ext == ".npy":
        return _read_npy(path)
    if ext == ".npz":
        return _read_npz(path)
    raise ValueError(f"path: unsupported map file extension {path.suffix!r} in {path} (.yaml, .yml, .png, .npy, .npz)")


def write_map(gridmap: GridMap, path, **options) -> None:
    """Writes a map by extension: ``.yaml``/``.yml`` (map_server YAML + image; options ``image_format``, ``mode``),
    ``.png`` (dungeon-nav colours), ``.npy`` (the grid alone), ``.npz`` (grid, resolution, origin, origin_yaw)."""
    if not isinstance(gridmap, GridMap):
        raise TypeError(f"gridmap: expected a GridMap, got {type(gridmap).__name__}")
    path = Path(path)
    if path.exists() and not path.is_file():  # a FIFO would block the write, a directory cannot take it
        raise MapFileError(f"{path}: exists and is not a regular file; not written")
    ext = path.suffix.lower()
    if ext in (".yaml", ".yml"):
        write_map_server(gridmap, path, **options)
        return
    if options:
        raise ValueError(f"options: {', '.join(options)} apply to .yaml maps only")
    if ext == ".png":
        write_dungeon(path, gridmap)
    elif ext == ".npy":
        np.save(path, gridmap.grid, allow_pickle=False)
    elif ext == ".npz":
        np.savez_compressed(path, grid=gridmap.grid, resolution=np.float64(gridmap.resolution),
                            origin=np.asarray(gridmap.origin, dtype=np.float64), origin_yaw=np.float64(gridmap.origin_yaw))
    else:
        raise ValueError(f"path: unsupported map file extension {path.suffix!r} in {path} (.yaml, .yml, .png, .npy, .npz)")
