//! Topic names of the log format (`docs/log-format.md`), in one place.

/// The fused voxel map of the cell (`hrc_msgs/msg/VoxelGrid`).
pub const FUSED_MAP: &str = "/rs4/voxels";
/// Cell centres as a point cloud, the alternative to a grid (`sensor_msgs/msg/PointCloud2`).
pub const MAP_POINTS: &str = "/rs4/points";
/// The recorded robot (`sensor_msgs/msg/JointState`).
pub const JOINT_STATES: &str = "/joint_states";
/// What the recorded safety layer commanded (`hrc_msgs/msg/SafetyState`).
pub const SAFETY: &str = "/rs4/safety";
/// Task events of the job (`hrc_msgs/msg/TaskEvent`).
pub const JOB_EVENTS: &str = "/job/events";

/// What a replay writes.
pub const REPLAY_JOINT_STATES: &str = "/replay/joint_states";
pub const REPLAY_SAFETY: &str = "/replay/safety";
pub const REPLAY_SCALING: &str = "/replay/scaling";
pub const REPLAY_EVENTS: &str = "/replay/events";
pub const REPLAY_HUMAN_POINTS: &str = "/replay/human_points";

/// One sensor's map before fusion: `/rs4/sensor_<k>/voxels`.
pub fn is_sensor_map(topic: &str) -> bool {
    topic.strip_prefix("/rs4/sensor_").and_then(|rest| rest.strip_suffix("/voxels")).is_some_and(|k| !k.is_empty())
}

/// The topic of sensor `k`'s map.
pub fn sensor_map(k: usize) -> String {
    format!("/rs4/sensor_{k}/voxels")
}
