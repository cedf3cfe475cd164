//! The rig's side of the trial-log contract (`docs/trial-log.md`): which topics, joints and
//! frames a rig uses ([`topics`]), the trial events ([`events`]), the transform tree
//! ([`tf`]) and the robot's links in it ([`robot`], sized by a URDF: [`urdf`]), how a log's time lines split into attempts ([`attempts`]), and the writers of
//! contract logs: the recorder the simulator uses ([`writer`]) and deterministic synthetic logs
//! for tests ([`synthetic`]).

pub mod attempts;
pub mod events;
pub mod robot;
pub mod synthetic;
pub mod tf;
pub mod topics;
pub mod urdf;
pub mod writer;
