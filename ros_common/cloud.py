"""PointCloud2 <-> (N,3) float32 at the ROS edge, for every node.

`cloud_to_xyz` reads x/y/z from any valid `sensor_msgs/PointCloud2` layout without copying
the buffer first: organized (height > 1) or not, fields at any offset and in any order,
padded `point_step`, padded `row_step`, FLOAT32 or FLOAT64 (any numeric type in fact),
little- or big-endian as flagged by `is_bigendian`. Non-finite points (NaN/Inf in any of x,
y, z) are dropped before anything else: one NaN reaching the network silently turns its
output into NaN. A layout that cannot be read raises `CloudLayoutError` naming what is
wrong, so the node can log it and skip the cloud.

`xyz_to_cloud` is the inverse and can also write the awkward layouts above; tests and the
benchmarks use it to produce the clouds a camera driver might send.

Only message attributes are touched here (no rclpy node, no executor).
"""

from __future__ import annotations

import numpy as np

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
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    n = height * width
    if n == 0:
        return np.empty((0, 3), np.float32), 0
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
    buf = np.frombuffer(data, dtype=np.uint8)
    size = np.dtype(formats[0]).itemsize
    if (len(set(formats)) == 1 and offsets[1] - offsets[0] == size
            and offsets[2] - offsets[1] == size):
        # x, y, z adjacent and of one type (the usual layout): one strided (H, W, 3) view.
        view = np.ndarray(shape=(height, width, 3), dtype=formats[0], buffer=buf,
                          offset=offsets[0], strides=(row_step, point_step, size))
        xyz = view.astype(np.float32).reshape(n, 3)
    else:
        dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets,
                          "itemsize": point_step})
        view = np.ndarray(shape=(height, width), dtype=dtype, buffer=buf,
                          strides=(row_step, point_step))
        xyz = np.empty((n, 3), np.float32)
        for i, name in enumerate(names):
            xyz[:, i] = view[name].reshape(n)
    finite = np.isfinite(xyz).all(axis=1)
    return (xyz if finite.all() else xyz[finite]), n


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
