//! Opening the logs of a review in the background, so that the list shows at once and fills in:
//! an archive's logs are opened a few at a time on every core (from their attempt indexes when
//! they have them, indexing them when not), and handed to the UI in the order given.

use std::{
    path::PathBuf,
    sync::mpsc::{self, Receiver},
    thread,
};

use crate::log::{ReadOptions, TrialLog};

/// One log, opened or not.
pub enum Loaded {
    Log(Box<TrialLog>),
    /// Why the log could not be opened (naming it).
    Failed(String),
}

pub struct Loader {
    rx: Receiver<Loaded>,
    pub total: usize,
}

/// Starts opening `paths` with `options`.
pub fn spawn(paths: Vec<PathBuf>, options: ReadOptions) -> Loader {
    let (tx, rx) = mpsc::channel();
    let total = paths.len();
    thread::spawn(move || {
        use rayon::prelude::*;
        // A few logs per core at a time: in order for the UI, and at most that many logs' chunks
        // decompressed at once.
        for batch in paths.chunks(2 * rayon::current_num_threads()) {
            let opened: Vec<Loaded> = batch
                .par_iter()
                .map(|p| match TrialLog::open(p, &options) {
                    Ok(log) => Loaded::Log(Box::new(log)),
                    Err(e) => Loaded::Failed(format!("not opened: {e}")),
                })
                .collect();
            for l in opened {
                // Ends when the UI quits and drops the receiver.
                if tx.send(l).is_err() {
                    return;
                }
            }
        }
    });
    Loader { rx, total }
}

impl Loader {
    /// Every log opened since the last call, without waiting.
    pub fn ready(&self) -> Vec<Loaded> {
        self.rx.try_iter().collect()
    }
}
