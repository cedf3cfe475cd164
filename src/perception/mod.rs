//! Perception: from a depth frame to the network's input. Owns depth-to-cloud, table removal,
//! object segmentation, and the pre-processing the model contract fixes ([`prepare`]): centring,
//! scaling into [-1, 1]^3, sampling 1024 points and putting them in the canonical order.

pub mod cloud;
pub mod prepare;
pub mod segment;
