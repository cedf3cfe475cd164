//! `graspcaps review`: the terminal UI in which an operator steps through attempts, sees the
//! depth frame, the cloud, the predicted grasp and the robot state, labels outcomes and true
//! classes, and watches the statistics. State ([`app`]) is kept apart from drawing ([`ui`], with
//! what it marks on the depth frame computed apart, [`marks`]) and from input ([`keys`]); labels live in the journal ([`crate::labels::journal`]); inference runs on a
//! background worker ([`worker`]) so the UI never waits for it; an archive's logs are opened in
//! the background too ([`loader`]), joining the list as they come.

pub mod app;
pub mod export;
pub mod keys;
pub mod loader;
pub mod marks;
pub mod ui;
pub mod worker;

use std::{
    path::PathBuf,
    sync::Arc,
    time::{Duration, Instant},
};

use ratatui::crossterm::{
    event::{self, DisableMouseCapture, EnableMouseCapture},
    execute,
};

use crate::log::{TrialLog, follow::Follower};

/// Why a review ended in an error.
#[derive(Debug, thiserror::Error)]
pub enum ReviewError {
    /// No log opened: each one's error, a line each.
    #[error("{}", .0.join("\n"))]
    NoLog(Vec<String>),
    /// The terminal could not be drawn or read.
    #[error("{0}")]
    Terminal(#[from] std::io::Error),
    /// Labels the operator gave that could not be saved: how many, and why.
    #[error("{count} label(s) were not saved:\n  {}", .why.join("\n  "))]
    Unsaved { count: usize, why: Vec<String> },
    /// The labelled copy of a log that could not be written: the file, and why.
    #[error("{}: {problem}", path.display())]
    File { path: PathBuf, problem: String },
}

impl ReviewError {
    fn file(path: &std::path::Path, problem: impl Into<String>) -> Self {
        ReviewError::File {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }
}

/// How often a followed log is looked at.
const FOLLOW_EVERY: Duration = Duration::from_millis(250);

/// Runs the UI until the operator quits. `logs` are shown at once; `loader`'s logs join the list
/// as they are opened, with a progress line. `models` are replayed in turn (`m` switches which
/// one's predictions are shown); none runs without inference. `followers`
/// holds, for each log followed while it is recorded, its index and its [`Follower`]; `failed`
/// says which logs could not be opened (shown among the messages). When no log opens at all,
/// the UI ends with their errors.
pub fn run(
    logs: Vec<TrialLog>,
    loader: Option<loader::Loader>,
    models: Vec<PathBuf>,
    mut followers: Vec<(usize, Follower)>,
    mut failed: Vec<String>,
) -> Result<(), ReviewError> {
    let logs: Vec<Arc<TrialLog>> = logs.into_iter().map(Arc::new).collect();
    let mut app = app::App::shared(logs.clone());
    app.messages.extend(failed.iter().cloned());
    if let Some(l) = &loader {
        app.loading.total = l.total;
    }
    let finished = |app: &app::App| {
        app.rows
            .iter()
            .filter(|r| !app.attempt(**r).in_progress)
            .count()
    };
    // No worker (and no model in memory) until there is something to replay.
    let wanted = |app: &app::App, following: bool| !app.rows.is_empty() || following;
    let mut worker = (!models.is_empty() && wanted(&app, !followers.is_empty()))
        .then(|| worker::spawn(logs, models.clone()));
    if worker.is_some() {
        app.progress.total = finished(&app);
    }
    let mut looked = Instant::now();
    let mut terminal = ratatui::init();
    let _ = execute!(std::io::stdout(), EnableMouseCapture);
    let result = (|| -> Result<(), ReviewError> {
        let mut geometry = ui::ListGeometry::default();
        while !app.quit {
            if !followers.is_empty() && looked.elapsed() >= FOLLOW_EVERY {
                looked = Instant::now();
                followers.retain_mut(|(i, f)| match f.poll() {
                    Ok(Some(log)) => {
                        let log = Arc::new(log);
                        let ended = app.replace_log(*i, log.clone());
                        if let Some(w) = &worker {
                            w.submit(*i, log, ended);
                        }
                        !f.finished
                    }
                    Ok(None) => !f.finished,
                    Err(e) => {
                        app.messages.push(e.to_string());
                        false
                    }
                });
                if worker.is_some() {
                    app.progress.total = finished(&app);
                }
            }
            if let Some(l) = &loader {
                let (added, errors) = app.add_loaded(l.ready());
                failed.extend(errors);
                if !added.is_empty() {
                    if worker.is_none() && !models.is_empty() && wanted(&app, false) {
                        worker = Some(worker::spawn(Vec::new(), models.clone()));
                    }
                    if let Some(w) = &worker {
                        for (i, log) in added {
                            w.submit_finished(i, log);
                        }
                        app.progress.total = finished(&app);
                    }
                }
                if app.loading.finished() && app.logs.is_empty() && followers.is_empty() {
                    return Err(ReviewError::NoLog(std::mem::take(&mut failed)));
                }
            }
            if let Some(w) = &worker {
                w.drain(&mut app);
            }
            if app.screen == app::Screen::Attempt {
                app.load_depth();
            }
            terminal.draw(|f| geometry = ui::draw(f, &app))?;
            // Idle, wait for a key (or the next look at a followed log).
            let wait = if !app.loading.finished() {
                Duration::from_millis(30)
            } else if followers.is_empty() {
                Duration::from_millis(100)
            } else {
                FOLLOW_EVERY.saturating_sub(looked.elapsed())
            };
            if event::poll(wait)? {
                let ev = event::read()?;
                if let Some(a) = keys::action(&app, &ev, geometry.top, geometry.offset) {
                    app.apply(a);
                }
            }
        }
        Ok(())
    })();
    let _ = execute!(std::io::stdout(), DisableMouseCapture);
    ratatui::restore();
    result?;
    if app.unsaved.is_empty() {
        return Ok(());
    }
    let mut why = app.unsaved.clone();
    why.dedup();
    Err(ReviewError::Unsaved {
        count: app.unsaved.len(),
        why,
    })
}
