//! Background inference for the review UI: one thread that loads the models once and replays the
//! logs' attempts in order, with each model in turn (the logs the UI opened, shared, not opened a second time) (taking a log's cache when it matches, writing it when done), sending
//! each result over a channel that the UI drains between frames.

use std::{
    path::PathBuf,
    sync::{
        Arc,
        mpsc::{self, Receiver, Sender},
    },
    thread,
};

use super::app::App;
use crate::{
    grasp::Settings,
    log::TrialLog,
    model::Model,
    replay::{self, AttemptReplay},
};

pub enum Message {
    /// Model `0` (its index among the models) loaded, as `1`.
    Model(usize, String),
    Done {
        model: usize,
        log: usize,
        attempt: usize,
        replay: Box<AttemptReplay>,
    },
    Failed(String),
}

pub struct Worker {
    rx: Receiver<Message>,
    jobs: Sender<Job>,
}

/// Attempts of one log to replay (indices into its attempts).
struct Job {
    log_index: usize,
    log: Arc<TrialLog>,
    attempts: Vec<usize>,
}

/// Starts the worker on every finished attempt of `logs`, replayed with each of `models` (the
/// first's predictions shown first); [`Worker::submit`] adds more.
pub fn spawn(logs: Vec<Arc<TrialLog>>, models: Vec<PathBuf>) -> Worker {
    let (tx, rx) = mpsc::channel();
    let (jobs, queue) = mpsc::channel::<Job>();
    thread::spawn(move || {
        let mut loaded = Vec::new();
        for (mi, path) in models.iter().enumerate() {
            match Model::load(path) {
                Ok(model) => {
                    let _ = tx.send(Message::Model(
                        mi,
                        format!(
                            "{} ({} {})",
                            model.path().display(),
                            model.meta.arch,
                            model.meta.preset
                        ),
                    ));
                    loaded.push(model);
                }
                Err(e) => {
                    let _ = tx.send(Message::Failed(e.to_string()));
                    return;
                }
            }
        }
        let settings = Settings::default();
        // Ends when the UI drops its sender (it quit).
        for job in queue {
            let (li, log) = (job.log_index, &job.log);
            let whole = job.attempts.len() == log.attempts.len()
                && log.attempts.iter().all(|a| !a.in_progress);
            for (mi, model) in loaded.iter().enumerate() {
                // False once the UI has quit.
                let send = |ai: usize, r: AttemptReplay| {
                    tx.send(Message::Done {
                        model: mi,
                        log: li,
                        attempt: ai,
                        replay: Box::new(r),
                    })
                    .is_ok()
                };
                if whole && let Some(r) = replay::cached(log, model, &settings, 1) {
                    for (ai, a) in r.attempts.into_iter().enumerate() {
                        if !send(ai, a) {
                            return;
                        }
                    }
                    continue;
                }
                let mut done = Vec::new();
                for &ai in &job.attempts {
                    let r = replay::attempt(log, &log.attempts[ai], model, &settings, 1);
                    done.push(r.clone());
                    if !send(ai, r) {
                        return;
                    }
                }
                if whole {
                    replay::store(log, model, &settings, 1, done);
                }
            }
        }
    });
    let worker = Worker { rx, jobs };
    for (li, log) in logs.into_iter().enumerate() {
        worker.submit_finished(li, log);
    }
    worker
}

impl Worker {
    /// Queues every finished attempt of log `log_index`.
    pub fn submit_finished(&self, log_index: usize, log: Arc<TrialLog>) {
        let finished: Vec<usize> = (0..log.attempts.len())
            .filter(|&ai| !log.attempts[ai].in_progress)
            .collect();
        self.submit(log_index, log, finished);
    }

    /// Queues attempts of log `log_index` (as `log` now is) for replay.
    pub fn submit(&self, log_index: usize, log: Arc<TrialLog>, attempts: Vec<usize>) {
        if !attempts.is_empty() {
            let _ = self.jobs.send(Job {
                log_index,
                log,
                attempts,
            });
        }
    }

    /// Applies every result that has arrived.
    pub fn drain(&self, app: &mut App) {
        while let Ok(m) = self.rx.try_recv() {
            match m {
                Message::Model(i, name) => app.model_loaded(i, name),
                Message::Done {
                    model,
                    log,
                    attempt,
                    replay,
                } => app.predicted_by(model, log, attempt, *replay),
                Message::Failed(e) => {
                    app.progress.error = Some("failed (see message)".into());
                    app.messages.push(e);
                }
            }
        }
    }
}
