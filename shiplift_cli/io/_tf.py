"""ROS 2 ``/tf`` snapshots: ``{child frame: (parent frame, H_parent_child)}`` and lookups in them.

A reader keeps the latest transform per child as ``tf2_msgs/TFMessage``s arrive (``/tf`` and
``/tf_static`` alike) and asks for the pose of one frame in another through their common root,
as tf2's ``lookupTransform`` does for a single time (no interpolation: a recording's static
extrinsics and a slow robot base are what the readers need).
"""

from __future__ import annotations

import numpy as np

from ..spatial import H_from_Rp, matrix_from_quat

__all__ = ["tf_entries", "tf_between"]


def tf_entries(msg) -> dict:
    """{child frame: (parent frame, H_parent_child)} of a decoded tf2_msgs/TFMessage."""
    out = {}
    for tr in msg.transforms:
        q, p = tr.transform.rotation, tr.transform.translation
        out[str(tr.child_frame_id)] = (str(tr.header.frame_id), H_from_Rp(
            matrix_from_quat([q.x, q.y, q.z, q.w]), [p.x, p.y, p.z]))
    return out


def tf_between(tf: dict, target: str, source: str) -> np.ndarray | None:
    """H_target_source from a /tf snapshot ``{child: (parent, H_parent_child)}``, through their
    common root; None when the two frames are not connected."""
    def chain(frame):  # (root, H_root_frame)
        H = np.eye(4)
        for _ in range(64):  # a tree is never this deep; a loop ends here
            if frame not in tf:
                break
            parent, H_p_c = tf[frame]
            H = H_p_c @ H
            frame = parent
        return frame, H

    root_t, H_r_t = chain(target)
    root_s, H_r_s = chain(source)
    if root_t != root_s:
        return None
    return np.linalg.inv(H_r_t) @ H_r_s
