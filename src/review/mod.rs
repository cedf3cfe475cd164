//! `graspcaps review`: the terminal UI in which an operator steps through attempts, sees the
//! depth frame, the cloud, the predicted grasp and the robot state, labels outcomes and true
//! classes, and watches the statistics. State ([`app`]) is kept apart from drawing ([`ui`]) and
//! from input ([`keys`]); labels live in the journal ([`journal`]); inference runs on a
//! background worker ([`worker`]) so the UI never waits for it.

pub mod app;
pub mod export;
pub mod journal;
pub mod keys;
pub mod stats;
pub mod ui;
pub mod worker;

use std::{path::PathBuf, sync::Arc, time::Duration};

use ratatui::crossterm::{
    event::{self, DisableMouseCapture, EnableMouseCapture},
    execute,
};

use crate::log::TrialLog;

/// Runs the UI until the operator quits. `model: None` runs without inference.
pub fn run(logs: Vec<TrialLog>, model: Option<PathBuf>) -> Result<(), String> {
    let logs: Vec<Arc<TrialLog>> = logs.into_iter().map(Arc::new).collect();
    let mut app = app::App::shared(logs.clone());
    // No worker (and no model in memory) when there is nothing to replay.
    let worker = model
        .filter(|_| !app.rows.is_empty())
        .map(|m| worker::spawn(logs, m));
    if worker.is_some() {
        app.progress.total = app.rows.len();
    }
    let mut terminal = ratatui::init();
    let _ = execute!(std::io::stdout(), EnableMouseCapture);
    let result = (|| -> Result<(), String> {
        let mut geometry = ui::ListGeometry::default();
        while !app.quit {
            if let Some(w) = &worker {
                w.drain(&mut app);
            }
            if app.screen == app::Screen::Attempt {
                app.load_depth();
            }
            terminal
                .draw(|f| geometry = ui::draw(f, &app))
                .map_err(|e| e.to_string())?;
            if event::poll(Duration::from_millis(100)).map_err(|e| e.to_string())? {
                let ev = event::read().map_err(|e| e.to_string())?;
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
    Err(format!(
        "{} label(s) were not saved:\n  {}",
        app.unsaved.len(),
        why.join("\n  ")
    ))
}
