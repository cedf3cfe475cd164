//! A log's files: the MCAP container and its records ([`container`]) and rosbag2 bag folders
//! that make one log of several files ([`bag`]).

pub mod bag;
pub mod container;
