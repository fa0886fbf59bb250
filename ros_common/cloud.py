"""PointCloud2 <-> (N,3) float32 at the ROS edge, for every node.

`cloud_to_xyz` reads x/y/z from any valid `sensor_msgs/PointCloud2` layout without copying
the buffer first: organized (height > 1) or not, fields at any offset and in any order,
padded `point_step`, padded `row_step`, FLOAT32 or FLOAT64 (any numeric type in fact),
little- or big-endian as flagged by `is_bigendian`. Non-finite points (NaN/Inf in any of x,
y, z) are dropped before anything else: one NaN reaching the network silently turns its
output into NaN. A layout that cannot be read raises `CloudLayoutError` naming what is
wrong, so the node can log it and skip the cloud.

`xyz_in_both_byte_orders` reads an even sample of the points with the byte order the message
claims and with the other one, NaN kept: graspnet_ros.cloud_checks judges from it whether
`is_bigendian` is true (a wrong flag reads as 1e30s, denormals and NaN).

`xyz_to_cloud` is the inverse and can also write the awkward layouts above; tests and the
benchmarks use it to produce the clouds a camera driver might send.

Only message attributes are touched here (no rclpy node, no executor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ros_common.columns import finite_rows

# sensor_msgs/PointField datatype constants -> numpy scalar kind and size.
_FIELD_TYPES: dict[int, tuple[str, int]] = {
    1: ("i1", 1),   # INT8
    2: ("u1", 1),   # UINT8
    3: ("i2", 2),   # INT16
    4: ("u2", 2),   # UINT16
    5: ("i4", 4),   # INT32
    6: ("u4", 4),   # UINT32
    7: ("f4", 4),   # FLOAT32
    8: ("f8", 8),   # FLOAT64
}
_TYPE_OF_DTYPE = {np.dtype(np.float32): 7, np.dtype(np.float64): 8}


class CloudLayoutError(ValueError):
    """The PointCloud2's fields/steps/data do not describe a readable x/y/z cloud."""


def cloud_to_xyz(msg, fields: tuple[str, str, str] = ("x", "y", "z")) -> np.ndarray:
    """(N,3) float32 of the finite points of a PointCloud2, in the message's own frame.

    Raises CloudLayoutError for a layout that cannot be read (missing field, steps that do
    not fit, data shorter than height * row_step, unknown datatype).
    """
    xyz, _ = cloud_to_xyz_with_count(msg, fields)
    return xyz


def cloud_to_xyz_with_count(msg, fields: tuple[str, str, str] = ("x", "y", "z")
                            ) -> tuple[np.ndarray, int]:
    """As cloud_to_xyz, plus the number of points in the message before NaN/Inf removal."""
    layout = _layout(msg, fields)
    if layout is None:
        return np.empty((0, 3), np.float32), 0
    xyz = _read(layout).astype(np.float32).reshape(-1, 3)
    finite = finite_rows(xyz)
    return (xyz if finite.all() else xyz[finite]), len(xyz)


def cloud_to_xyz_decimated(msg, max_points: int, fields: tuple[str, str, str] = ("x", "y", "z")
                           ) -> tuple[np.ndarray, int]:
    """The finite points of every k-th row and column of an organised cloud (every k**2-th
    point of an unorganised one), with k the smallest stride that reads at most max_points;
    plus the message's point count. Only the points kept are read: a viewer's cheap preview."""
    layout = _layout(msg, fields)
    if layout is None:
        return np.empty((0, 3), np.float32), 0
    n = layout.height * layout.width
    k = max(1, math.ceil(math.sqrt(n / max(1, max_points))))
    while math.ceil(layout.height / k) * math.ceil(layout.width / k) > max_points and layout.height > 1:
        k += 1
    rows, cols = (k, k) if layout.height > 1 else (1, k * k)
    xyz = _read(layout, rows, cols).astype(np.float32).reshape(-1, 3)
    return xyz[finite_rows(xyz)], n


def xyz_in_both_byte_orders(msg, max_points: int = 20000,
                            fields: tuple[str, str, str] = ("x", "y", "z")
                            ) -> tuple[np.ndarray, np.ndarray]:
    """(as flagged, as the other byte order): (M,3) float64 x/y/z of up to about max_points
    points taken evenly over the cloud, NaN/Inf kept, read once with the byte order that
    `is_bigendian` claims and once with the opposite one (a plausibility check of the flag:
    graspnet_ros.cloud_checks). Raises CloudLayoutError as cloud_to_xyz does."""
    layout = _layout(msg, fields)
    if layout is None:
        return np.empty((0, 3)), np.empty((0, 3))
    h, w = layout.height, layout.width
    step = max(1, int(np.ceil(h * w / max(1, max_points))))
    # rows and columns strided so that about max_points points remain
    sh = min(h, max(1, int(np.sqrt(step)))) if h > 1 else 1
    sw = int(np.ceil(step / sh))
    with np.errstate(invalid="ignore", over="ignore"):   # the wrong order reads as NaNs
        return tuple(_read(layout, rows=sh, cols=sw, swap=swap).astype(np.float64).reshape(-1, 3)
                     for swap in (False, True))


@dataclass(frozen=True)
class _Layout:
    height: int
    width: int
    point_step: int
    row_step: int
    names: tuple[str, ...]
    formats: tuple[str, ...]     # numpy type strings with the flagged byte order
    offsets: tuple[int, ...]
    buf: np.ndarray


def _layout(msg, fields: tuple[str, str, str]) -> _Layout | None:
    """The checked x/y/z layout of a PointCloud2 (None for a cloud without points)."""
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    n = height * width
    if n == 0:
        return None
    by_name = {f.name: f for f in msg.fields}
    missing = [name for name in fields if name not in by_name]
    if missing:
        raise CloudLayoutError(f"no field {', '.join(missing)} (fields: "
                               f"{', '.join(by_name) or 'none'})")
    endian = ">" if msg.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for name in fields:
        f = by_name[name]
        if int(f.datatype) not in _FIELD_TYPES:
            raise CloudLayoutError(f"field {name} has unknown datatype {f.datatype}")
        kind, size = _FIELD_TYPES[int(f.datatype)]
        if int(f.count) < 1:
            raise CloudLayoutError(f"field {name} has count {f.count}")
        if int(f.offset) + size > point_step:
            raise CloudLayoutError(f"field {name} (offset {f.offset}, {size} bytes) does not "
                                   f"fit in point_step {point_step}")
        names.append(name)
        formats.append(endian + kind)
        offsets.append(int(f.offset))
    if row_step < width * point_step:
        raise CloudLayoutError(f"row_step {row_step} < width {width} x point_step {point_step}")
    data = msg.data
    nbytes = len(data)
    # The last row may end right after its last point (no trailing row padding).
    needed = (height - 1) * row_step + width * point_step
    if nbytes < needed:
        raise CloudLayoutError(f"data has {nbytes} bytes, layout needs {needed} "
                               f"({height}x{width}, point_step {point_step}, row_step {row_step})")
    return _Layout(height, width, point_step, row_step, tuple(names), tuple(formats),
                   tuple(offsets), np.frombuffer(data, dtype=np.uint8))


def _read(lay: _Layout, rows: int = 1, cols: int = 1, swap: bool = False) -> np.ndarray:
    """(h, w, 3) x/y/z of every `rows`-th row and `cols`-th column, in the fields' own
    numeric type, with the flagged byte order or (swap) the opposite one."""
    formats = lay.formats
    if swap:
        formats = tuple({"<": ">", ">": "<"}[f[0]] + f[1:] for f in formats)
    size = np.dtype(formats[0]).itemsize
    o = lay.offsets
    if len(set(formats)) == 1 and o[1] - o[0] == size and o[2] - o[1] == size:
        # x, y, z adjacent and of one type (the usual layout): one strided (H, W, 3) view.
        view = np.ndarray(shape=(lay.height, lay.width, 3), dtype=formats[0], buffer=lay.buf,
                          offset=o[0], strides=(lay.row_step, lay.point_step, size))
        return view[::rows, ::cols]
    dtype = np.dtype({"names": list(lay.names), "formats": list(formats), "offsets": list(o),
                      "itemsize": lay.point_step})
    view = np.ndarray(shape=(lay.height, lay.width), dtype=dtype, buffer=lay.buf,
                      strides=(lay.row_step, lay.point_step))[::rows, ::cols]
    xyz = np.empty((*view.shape, 3), np.float64)
    for i, name in enumerate(lay.names):
        xyz[..., i] = view[name]
    return xyz


def xyz_to_cloud(points: np.ndarray, frame_id: str, stamp=None, *, dtype=np.float32,
                 organized: tuple[int, int] | None = None, big_endian: bool = False,
                 extra_fields: tuple[str, ...] = (), field_order: tuple[str, ...] | None = None,
                 point_pad: int = 0, row_pad: int = 0):
    """A sensor_msgs/PointCloud2 holding `points` (N,3) with the layout asked for.

    organized=(height, width) with height * width == N; extra_fields are FLOAT32 fields
    filled with their index; field_order orders x/y/z and the extras in memory (default
    x, y, z, extras...); point_pad / row_pad add unused bytes per point / per row.
    """
    from sensor_msgs.msg import PointCloud2, PointField

    plain = (organized is None and not big_endian and not extra_fields and field_order is None
             and point_pad == 0 and row_pad == 0 and np.dtype(dtype) == np.float32)
    if plain:  # what a camera driver sends: packed little-endian x y z float32, one row
        return _packed_xyz_cloud(np.asarray(points, dtype=np.float32).reshape(-1, 3),
                                 frame_id, stamp)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    height, width = organized if organized is not None else (1, n)
    if height * width != n:
        raise ValueError(f"organized {height}x{width} does not hold {n} points")
    dt = np.dtype(dtype)
    if dt not in _TYPE_OF_DTYPE:
        raise ValueError(f"unsupported coordinate dtype {dt}")
    order = field_order or ("x", "y", "z", *extra_fields)
    if sorted(order) != sorted(("x", "y", "z", *extra_fields)):
        raise ValueError(f"field_order {order} must list x, y, z and the extra fields once")
    endian = ">" if big_endian else "<"
    names, formats, offsets, fields = [], [], [], []
    offset = 0
    for name in order:
        kind, size, datatype = ((dt.str[1:], dt.itemsize, _TYPE_OF_DTYPE[dt])
                                if name in "xyz" else ("f4", 4, PointField.FLOAT32))
        names.append(name)
        formats.append(endian + kind)
        offsets.append(offset)
        fields.append(PointField(name=name, offset=offset, datatype=datatype, count=1))
        offset += size
    point_step = offset + point_pad
    row_step = width * point_step + row_pad
    struct = np.dtype({"names": names, "formats": formats, "offsets": offsets,
                       "itemsize": point_step})
    rows = np.zeros((height, row_step), np.uint8)
    view = np.ndarray(shape=(height, width), dtype=struct, buffer=rows,
                      strides=(row_step, point_step))
    for i, name in enumerate("xyz"):
        view[name] = points[:, i].reshape(height, width)
    for k, name in enumerate(extra_fields):
        view[name] = float(k + 1)
    msg = PointCloud2()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.height, msg.width = height, width
    msg.fields = fields
    msg.is_bigendian = big_endian
    msg.point_step, msg.row_step = point_step, row_step
    msg.data = rows.tobytes()
    msg.is_dense = bool(np.isfinite(points).all())
    return msg


def _packed_xyz_cloud(points: np.ndarray, frame_id: str, stamp):
    from sensor_msgs.msg import PointCloud2, PointField

    msg = PointCloud2()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.height, msg.width = 1, len(points)
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, n in enumerate("xyz")]
    msg.is_bigendian, msg.point_step, msg.row_step = False, 12, 12 * len(points)
    msg.data = np.ascontiguousarray(points).tobytes()
    msg.is_dense = bool(np.isfinite(points).all())
    return msg
