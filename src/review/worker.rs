//! Background inference for the review UI: one thread that loads the model once and replays the
//! logs' attempts in order (the logs the UI opened, shared, not opened a second time) (taking a log's cache when it matches, writing it when done), sending
//! each result over a channel that the UI drains between frames.

use std::{
    path::PathBuf,
    sync::{
        Arc,
        mpsc::{self, Receiver},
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
    Model(String),
    Done {
        log: usize,
        attempt: usize,
        replay: Box<AttemptReplay>,
    },
    Failed(String),
}

pub struct Worker {
    rx: Receiver<Message>,
}

/// Starts the worker; it reports every attempt of `logs`, in order.
pub fn spawn(logs: Vec<Arc<TrialLog>>, model: PathBuf) -> Worker {
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        let model = match Model::load(&model) {
            Ok(m) => m,
            Err(e) => {
                let _ = tx.send(Message::Failed(e.to_string()));
                return;
            }
        };
        let _ = tx.send(Message::Model(format!(
            "{} ({} {})",
            model.path().display(),
            model.meta.arch,
            model.meta.preset
        )));
        let settings = Settings::default();
        for (li, log) in logs.iter().enumerate() {
            if let Some(r) = replay::cached(log, &model, &settings, 1) {
                for (ai, a) in r.attempts.into_iter().enumerate() {
                    if tx
                        .send(Message::Done {
                            log: li,
                            attempt: ai,
                            replay: Box::new(a),
                        })
                        .is_err()
                    {
                        return;
                    }
                }
                continue;
            }
            let mut done = Vec::new();
            for (ai, a) in log.attempts.iter().enumerate() {
                let r = replay::attempt(log, a, &model, &settings, 1);
                done.push(r.clone());
                if tx
                    .send(Message::Done {
                        log: li,
                        attempt: ai,
                        replay: Box::new(r),
                    })
                    .is_err()
                {
                    return;
                }
            }
            replay::store(log, &model, &settings, 1, done);
        }
    });
    Worker { rx }
}

impl Worker {
    /// Applies every result that has arrived.
    pub fn drain(&self, app: &mut App) {
        while let Ok(m) = self.rx.try_recv() {
            match m {
                Message::Model(name) => app.progress.model = Some(name),
                Message::Done {
                    log,
                    attempt,
                    replay,
                } => app.predicted(log, attempt, *replay),
                Message::Failed(e) => {
                    app.progress.error = Some("failed (see message)".into());
                    app.messages.push(e);
                }
            }
        }
    }
}
