"""Triangle meshes of the objects in a scene: LEGO Duplo bricks, cylinders and boxes.

Every shape has its frame at the centre of its body (studs excluded), z up. The brick frame {b}
of a Duplo 2x4: x along the long side (63.8 mm), y along the short side (31.8 mm), z out of the
studs; the body spans z = -9.6 .. +9.6 mm and the studs reach z = +14.1 mm. A brick resting on
the floor (z = 0 in the world) therefore has its origin 9.6 mm above it. The 2x4 brick looks the
same after a half turn about its z axis, so ``H_b`` and ``H_b Rz(pi)`` describe one pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Shape", "DUPLO_PITCH", "DUPLO_HEIGHT", "STUD_DIAMETER", "STUD_HEIGHT", "STUD_BORE",
           "STUD_BORE_DEPTH", "duplo",
           "box", "cylinder", "BRICK_2X4", "BRICK_2X4_HOLLOW", "brick_corners_b"]

DUPLO_PITCH = 0.016      # stud pitch [m]; a 2x4 body is 4 x 16 - 0.2 mm long
DUPLO_PLAY = 0.0002      # clearance taken off each side length [m]
DUPLO_HEIGHT = 0.0192    # body height without studs [m]
STUD_DIAMETER = 0.0094   # [m]
STUD_HEIGHT = 0.0045     # [m]
STUD_BORE = 0.0066       # inner diameter of a real Duplo stud's hollow [m]
STUD_BORE_DEPTH = 0.003  # depth of that hollow below the stud's top [m]


@dataclass(frozen=True)
class Shape:
    """A closed triangle mesh in its own frame.

    Attributes
    ----------
    name : str  e.g. ``duplo_2x4``.
    vertices : ndarray, shape (V, 3)  [m].
    triangles : ndarray, shape (T, 3)  Vertex indices (uint32).
    half_size : ndarray, shape (3,)  Half extents of the body box [m] (studs excluded).
    """

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    half_size: np.ndarray

    @property
    def rest_z(self) -> float:
        """Height of the frame origin above the floor when the shape stands on it [m]."""
        return float(self.half_size[2])

    @property
    def footprint(self) -> np.ndarray:
        """Half extents in x and y [m] (of the bounding box for a cylinder)."""
        return self.half_size[:2]


def _box_mesh(half) -> tuple[np.ndarray, np.ndarray]:
    hx, hy, hz = half
    v = np.array([[sx * hx, sy * hy, sz * hz] for sz in (-1, 1) for sy in (-1, 1)
                  for sx in (-1, 1)])
    # outward-facing triangles of the 6 faces (vertex index = 4 iz + 2 iy + ix)
    f = np.array([[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
                  [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]])
    return v, f


def _cylinder_mesh(r: float, h: float, segments: int, z0: float = 0.0,
                   cx: float = 0.0, cy: float = 0.0, caps=(True, True)):
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1)
    bottom = np.column_stack([ring, np.full(segments, z0)])
    top = np.column_stack([ring, np.full(segments, z0 + h)])
    v = np.vstack([bottom, top, [[cx, cy, z0], [cx, cy, z0 + h]]])
    i = np.arange(segments)
    j = (i + 1) % segments
    side = np.vstack([np.column_stack([i, j, segments + j]), np.column_stack([i, segments + j,
                                                                              segments + i])])
    faces = [side]
    if caps[0]:
        faces.append(np.column_stack([np.full(segments, 2 * segments), j, i]))
    if caps[1]:
        faces.append(np.column_stack([np.full(segments, 2 * segments + 1), segments + i,
                                      segments + j]))
    return v, np.vstack(faces)


def _merge(parts) -> tuple[np.ndarray, np.ndarray]:
    vs, fs, n = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + n)
        n += len(v)
    return np.vstack(vs), np.vstack(fs)


def _tube_mesh(r_out: float, r_in: float, h: float, depth: float, segments: int, z0: float,
               cx: float, cy: float):
    """A hollow stud: outer wall, the ring on top, the inner wall (facing the axis) and the
    bore's floor ``depth`` below the top."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    c, s = np.cos(a), np.sin(a)
    zt, zb = z0 + h, z0 + h - depth

    def ring(r, z):
        return np.column_stack([cx + r * c, cy + r * s, np.full(segments, z)])

    # rings: 0 outer bottom, 1 outer top, 2 inner top, 3 inner bottom; then the bore's centre
    v = np.vstack([ring(r_out, z0), ring(r_out, zt), ring(r_in, zt), ring(r_in, zb),
                   [[cx, cy, zb]]])
    i = np.arange(segments)
    j = (i + 1) % segments
    o_b, o_t, n_t, n_b = (k * segments for k in range(4))
    faces = [np.column_stack([o_b + i, o_b + j, o_t + j]),    # outer wall, facing out
             np.column_stack([o_b + i, o_t + j, o_t + i]),
             np.column_stack([o_t + i, o_t + j, n_t + j]),    # top ring, facing up
             np.column_stack([o_t + i, n_t + j, n_t + i]),
             np.column_stack([n_b + i, n_t + j, n_b + j]),    # inner wall, facing the axis
             np.column_stack([n_b + i, n_t + i, n_t + j]),
             np.column_stack([np.full(segments, 4 * segments), n_b + i, n_b + j])]  # floor
    return v, np.vstack(faces)


def duplo(nx: int = 4, ny: int = 2, segments: int = 16, hollow: bool = False) -> Shape:
    """A LEGO Duplo brick of nx x ny studs (2x4: 63.8 x 31.8 x 19.2 mm plus 8 studs).

    ``hollow``: the studs are tubes, as on a real Duplo brick (a ring seen from above, bore
    6.6 mm wide and 3 mm deep); otherwise closed cylinders. The body, frame and name are the
    same either way."""
    half = np.array([nx * DUPLO_PITCH - DUPLO_PLAY, ny * DUPLO_PITCH - DUPLO_PLAY,
                     DUPLO_HEIGHT]) / 2
    parts = [_box_mesh(half)]
    for ix in range(nx):
        for iy in range(ny):
            cx, cy = (ix - (nx - 1) / 2) * DUPLO_PITCH, (iy - (ny - 1) / 2) * DUPLO_PITCH
            if hollow:
                parts.append(_tube_mesh(STUD_DIAMETER / 2, STUD_BORE / 2, STUD_HEIGHT,
                                        STUD_BORE_DEPTH, segments, half[2], cx, cy))
            else:
                parts.append(_cylinder_mesh(STUD_DIAMETER / 2, STUD_HEIGHT, segments,
                                            z0=half[2], cx=cx, cy=cy, caps=(False, True)))
    v, f = _merge(parts)
    return Shape(f"duplo_{ny}x{nx}", v, f.astype(np.uint32), half)


def box(sx: float, sy: float, sz: float) -> Shape:
    """A box of sides sx, sy, sz [m] centred on its frame."""
    half = np.array([sx, sy, sz], dtype=float) / 2
    v, f = _box_mesh(half)
    return Shape("box", v, f.astype(np.uint32), half)


def cylinder(radius: float, height: float, segments: int = 32) -> Shape:
    """An upright closed cylinder [m] centred on its frame."""
    v, f = _cylinder_mesh(radius, height, segments, z0=-height / 2)
    return Shape("cylinder", v, f.astype(np.uint32), np.array([radius, radius, height / 2]))


BRICK_2X4 = duplo(4, 2)
BRICK_2X4_HOLLOW = duplo(4, 2, segments=24, hollow=True)


def brick_corners_b(shape: Shape = BRICK_2X4) -> np.ndarray:
    """The 8 corners of a shape's body box in its own frame, shape (8, 3) [m].

    Order: index = 4 iz + 2 iy + ix with 0 for the minus side, so rows 4..7 are the top face.
    """
    return _box_mesh(shape.half_size)[0]
