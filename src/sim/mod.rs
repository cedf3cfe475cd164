//! Simulated trials, so everything runs without a robot: objects of eight shape classes,
//! isolated and piled scenes, depth rendered by ray casting, a three-box gripper checked with
//! parry, simulated-annealing grasp synthesis, and a recorder that writes trial logs to the
//! contract. `docs/simulation.md` documents the choices.

pub mod camera;
pub mod gripper;
pub mod objects;
pub mod perceive;
pub mod scene;
pub mod trial;
