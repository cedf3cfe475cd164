//! Simulated trials, so everything runs without a robot: objects of eight shape classes
//! ([`objects`]), isolated and piled scenes ([`scene`]), depth rendered by ray casting
//! ([`camera`]), the execution test against the true meshes ([`execution`]: the one meaning of
//! grasp success; [`lift`] lifts and shakes a grasp in rapier to check it), perception's view of a rendered frame with the truth kept ([`perceive`]), and
//! trials planned by a [`crate::grasp::planner::Planner`] and recorded to the log contract
//! ([`trial`]). `docs/simulation.md` documents the choices.

pub mod camera;
pub mod execution;
pub mod families;
pub mod lift;
pub mod objects;
pub mod perceive;
pub mod scene;
pub mod sensor;
pub mod trial;

use std::path::{Path, PathBuf};

/// What went wrong making or recording a simulated trial.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A catalogue or mesh file that cannot be read or used: the file, and what.
    #[error("{}: {problem}", path.display())]
    File { path: PathBuf, problem: String },
    /// An object whose mesh cannot be simulated.
    #[error("object {id}: {problem}")]
    Object { id: String, problem: String },
    /// The log could not be written.
    #[error("writing the log: {0}")]
    Write(#[from] mcap::McapError),
}

impl SimError {
    pub fn file(path: &Path, problem: impl Into<String>) -> Self {
        SimError::File {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }
}
