//! Readers of recorded joint values: the paper's text matrices, dVRK CSV exports and ROS1 bags.

pub mod matrix;
