//! The report's I/O: opening the logs (on every core; one that fails is listed, not fatal), reading their label journals (read-only: a report never
//! takes the operator's lock or writes labels), replaying every log with every model (through the
//! replay cache), and writing the output files atomically.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use super::{
    LogInput, ModelEntry, ModelInput, NotOpened, Report, ReportError, Tolerance, render::Format,
};
use crate::{
    grasp::Settings,
    labels::journal::{self, Label},
    log::{ReadOptions, TrialLog},
    model::Model,
    replay::{self, Replay},
};

/// Everything a report is built from.
pub struct Gathered {
    pub logs: Vec<TrialLog>,
    pub labels: Vec<BTreeMap<u32, Label>>,
    pub journal_warnings: Vec<Vec<String>>,
    pub models: Vec<(ModelEntry, Vec<Replay>)>,
    /// Class order for the confusion matrices: the first model's, else the simulator's.
    pub classes: Vec<String>,
    pub not_opened: Vec<NotOpened>,
}

/// Opens `logs`, loads their labels and replays them with each of `models`. `progress` hears
/// (model name, attempts done, attempts in all).
pub fn gather(
    logs: &[PathBuf],
    models: &[PathBuf],
    options: &ReadOptions,
    settings: &Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Gathered, ReportError> {
    // On every core; a log that fails to open is listed in the report, unless none opens.
    let results: Vec<Result<TrialLog, String>> = {
        use rayon::prelude::*;
        logs.par_iter()
            .map(|p| TrialLog::open(p, options).map_err(|e| e.to_string()))
            .collect()
    };
    let mut opened = Vec::new();
    let mut not_opened = Vec::new();
    for (path, r) in logs.iter().zip(results) {
        match r {
            Ok(log) => opened.push(log),
            Err(error) => not_opened.push(NotOpened {
                path: path.display().to_string(),
                error,
            }),
        }
    }
    if opened.is_empty() && !not_opened.is_empty() {
        let all: Vec<String> = not_opened.iter().map(|n| n.error.clone()).collect();
        return Err(ReportError::NoLog(all));
    }
    let mut labels = Vec::new();
    let mut journal_warnings = Vec::new();
    for log in &opened {
        let loaded = journal::load_log(log)?;
        labels.push(loaded.labels);
        journal_warnings.push(loaded.warnings);
    }
    let paths: Vec<&Path> = models.iter().map(|p| p.as_path()).collect();
    let names = super::model_names(&paths);
    let total: usize = opened.iter().map(|l| l.attempts.len()).sum();
    let mut replays = Vec::new();
    let mut classes = crate::classes::CLASSES.map(String::from).to_vec();
    for (i, (path, name)) in models.iter().zip(&names).enumerate() {
        let model = Model::load(path)?;
        if i == 0 && !model.meta.classes.is_empty() {
            classes = model.meta.classes.clone();
        }
        let mut done = 0;
        let mut per_log = Vec::new();
        for log in &opened {
            let r = replay::replay(log, &model, settings, 1, true, &mut |d, _| {
                progress(name, done + d, total)
            });
            done += log.attempts.len();
            per_log.push(r);
        }
        replays.push((
            ModelEntry {
                name: name.clone(),
                path: path.display().to_string(),
                sha256: model.sha256.clone(),
            },
            per_log,
        ));
    }
    Ok(Gathered {
        logs: opened,
        labels,
        journal_warnings,
        models: replays,
        classes,
        not_opened,
    })
}

impl Gathered {
    pub fn report(&self, tol: Tolerance) -> Report {
        let logs: Vec<LogInput> = self
            .logs
            .iter()
            .zip(&self.labels)
            .zip(&self.journal_warnings)
            .map(|((log, labels), w)| LogInput {
                log,
                labels,
                journal_warnings: w,
            })
            .collect();
        let models: Vec<ModelInput> = self
            .models
            .iter()
            .map(|(entry, replays)| ModelInput {
                entry: entry.clone(),
                replays: replays.iter().collect(),
            })
            .collect();
        let mut r = super::build(&logs, &models, &self.classes, tol);
        r.not_opened = self.not_opened.clone();
        r
    }
}

/// Writes the report in each format into `dir` (created when missing); each file is written to a
/// temporary name and renamed, so a crash never leaves half a report. Returns the files written.
pub fn write(r: &Report, dir: &Path, formats: &[Format]) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| ReportError::file(dir, format!("cannot create: {e}")))?;
    let mut written = Vec::new();
    for f in formats {
        let text = match f {
            Format::Md => super::render::markdown(r),
            Format::Html => super::render::html(r)?,
            Format::Csv => super::render::csv(r)?,
            Format::Json => super::render::json(r),
        };
        let path = dir.join(f.file_name());
        let tmp = dir.join(format!(".{}.tmp", f.file_name()));
        std::fs::write(&tmp, text)
            .map_err(|e| ReportError::file(&tmp, format!("cannot write: {e}")))?;
        std::fs::rename(&tmp, &path)
            .map_err(|e| ReportError::file(&path, format!("cannot write: {e}")))?;
        written.push(path);
    }
    Ok(written)
}
