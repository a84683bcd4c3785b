"""File formats: NumPy ``.npz`` + ``meta`` JSON, MCAP with ROS 2 messages, CSV export.

``io`` and ``hw`` are the only subpackages that touch files, ports and clocks.
"""

from ._atomic import (
    IMAGE_OUTPUT_SUFFIXES,
    atomic_output,
    check_output,
    check_output_dir,
    figure_suffixes,
    is_stdio,
    open_input,
)
from ._figures import save_figure
from ._image import (
    DEPTH_ENCODINGS,
    IMAGE_SUFFIXES,
    RAW_ENCODINGS,
    CameraInfo,
    camera_info_from_msg,
    decode_image,
    depth_m,
    field,
    image_kind,
)
from ._mcap import (
    LATCHED_TOPICS,
    MCAP_MAGIC,
    McapContents,
    McapMessage,
    McapWriter,
    RosTime,
    header,
    iter_mcap,
    open_mcap_writer,
    qos_profiles_yaml,
    stamp,
    stamp_ns,
    stamp_to_s,
)
from ._msgdefs import MSGDEFS, schema_text
from ._ros import (
    camera_info_msg,
    image_msg,
    joint_state_msg,
    pose_array_msg,
    pose_msg,
    pose_stamped_msg,
    tf_msg,
    transform_msg,
)
from ._series import (
    JointSeries,
    Trajectory,
    base_meta,
    load_npz,
    output_format,
    read_joint_series,
    read_trajectory,
    save_npz,
    sniff,
    write_joint_series,
    write_trajectory,
)
from ._streams import (
    CameraStream,
    classify_images,
    find_cameras,
    image_encodings,
    image_topics,
    nearest_topic,
    topic_matches,
)
from ._yaml import (
    POSE_NOTATION,
    check_keys,
    config_number,
    config_pose,
    config_vector,
    merge_config,
    parse_yaml,
    read_override,
    read_yaml,
)

__all__ = [
    "atomic_output", "is_stdio", "open_input", "check_output", "check_output_dir",
    "figure_suffixes", "IMAGE_OUTPUT_SUFFIXES", "IMAGE_SUFFIXES",
    "DEPTH_ENCODINGS", "RAW_ENCODINGS", "CameraInfo", "camera_info_from_msg", "decode_image",
    "depth_m", "field", "image_kind",
    "LATCHED_TOPICS", "MCAP_MAGIC", "qos_profiles_yaml",
    "McapContents", "McapMessage", "McapWriter", "header", "iter_mcap", "open_mcap_writer",
    "stamp", "stamp_ns", "stamp_to_s", "RosTime", "MSGDEFS", "schema_text", "save_figure",
    "CameraStream", "classify_images", "find_cameras", "image_encodings", "image_topics",
    "nearest_topic", "topic_matches",
    "camera_info_msg", "image_msg", "joint_state_msg", "pose_array_msg", "pose_msg",
    "pose_stamped_msg", "tf_msg", "transform_msg",
    "JointSeries", "Trajectory", "base_meta", "load_npz", "output_format", "read_joint_series",
    "read_trajectory", "save_npz", "sniff", "write_joint_series", "write_trajectory",
    "read_yaml", "read_override", "parse_yaml", "check_keys", "merge_config", "config_number",
    "config_vector", "config_pose", "POSE_NOTATION",
]
