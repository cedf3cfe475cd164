//! The review UI's state and everything that changes it, with no terminal in sight: rows of
//! attempts, selection and filters, labels with undo and redo (each change journaled before it
//! counts), predictions arriving from the background worker, and the statistics derived from all
//! of it. Rendering (`ui`) only reads this; keys (`keys`) only produce [`Action`]s.

use std::{collections::BTreeMap, sync::Arc};

use super::loader::Loaded;
use crate::{
    classes::CLASSES,
    labels::{
        journal::{self, Label, Opened, Verdict},
        summary::{self as stats, Row, Source, Summary},
    },
    log::{Attempt, DepthImage, Outcome, TrialLog, rig::attempts::closings},
    replay::AttemptReplay,
};

/// Which screen is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Screen {
    List,
    Attempt,
    Stats,
}

/// Which attempts the list shows.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Filter {
    pub class: Option<String>,
    pub scenario: Option<String>,
    pub outcome: OutcomeFilter,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OutcomeFilter {
    #[default]
    All,
    Unlabelled,
    Success,
    Failure,
}

impl OutcomeFilter {
    fn next(self) -> Self {
        match self {
            OutcomeFilter::All => OutcomeFilter::Unlabelled,
            OutcomeFilter::Unlabelled => OutcomeFilter::Success,
            OutcomeFilter::Success => OutcomeFilter::Failure,
            OutcomeFilter::Failure => OutcomeFilter::All,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            OutcomeFilter::All => "all",
            OutcomeFilter::Unlabelled => "unlabelled",
            OutcomeFilter::Success => "success",
            OutcomeFilter::Failure => "failure",
        }
    }
}

/// Text or choice being entered.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Input {
    None,
    Note(String),
    Class(usize),
}

/// Everything the user can ask for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    Quit,
    Next,
    Previous,
    NextUnlabelled,
    Select(usize),
    Open,
    Back,
    Show(Screen),
    CycleScreen,
    Mark(Verdict),
    ClearVerdict,
    StartClass,
    StartNote,
    InputChar(char),
    InputBackspace,
    InputUp,
    InputDown,
    InputConfirm,
    InputCancel,
    Undo,
    Redo,
    CycleOutcomeFilter,
    CycleClassFilter,
    CycleScenarioFilter,
    ToggleHelp,
    AcceptSuggestion,
    Export,
    NextModel,
    Resize,
}

/// One log under review.
pub struct LogState {
    /// Shared with the inference worker, which replays the same opened log.
    pub log: Arc<TrialLog>,
    pub labels: BTreeMap<u32, Label>,
    pub writer: Option<journal::Writer>,
    /// Why labels of this log are not being saved: another review holds the lock, the folder is
    /// read-only, or the last write failed (a full disk). Shown on every screen until a write
    /// succeeds.
    pub read_only: Option<String>,
}

impl LogState {
    /// Whether a label set now would be saved.
    pub fn saving(&self) -> bool {
        self.writer.is_some() && self.read_only.is_none()
    }
}

/// One row: an attempt of a log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RowRef {
    pub log: usize,
    pub attempt: usize,
}

/// Progress of the background inference.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Progress {
    pub done: usize,
    pub total: usize,
    pub error: Option<String>,
}

/// The models predictions come from (`review --model A --model B`): their names as they load, and
/// which one's predictions [`App::predictions`] holds; the others' wait in `stashed` until
/// [`App::next_model`] shows them.
#[derive(Debug, Clone, Default)]
pub struct Models {
    pub names: Vec<Option<String>>,
    pub shown: usize,
    stashed: Vec<BTreeMap<(usize, usize), AttemptReplay>>,
}

/// Logs still being opened in the background (an archive's first review indexes them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Loading {
    /// Logs opened or failed so far, of `total`.
    pub done: usize,
    pub total: usize,
}

impl Loading {
    pub fn finished(&self) -> bool {
        self.done >= self.total
    }
}

pub struct App {
    pub logs: Vec<LogState>,
    pub loading: Loading,
    pub rows: Vec<RowRef>,
    pub predictions: BTreeMap<(usize, usize), AttemptReplay>,
    pub visible: Vec<usize>,
    pub selected: usize,
    pub screen: Screen,
    pub filter: Filter,
    pub input: Input,
    pub help: bool,
    pub quit: bool,
    pub progress: Progress,
    pub models: Models,
    pub messages: Vec<String>,
    /// Why each label the operator set was refused (not saved), for the exit status.
    pub unsaved: Vec<String>,
    undo: Vec<(RowRef, Label)>,
    redo: Vec<(RowRef, Label)>,
    /// Decoded depth frame of the selected attempt.
    pub depth: Option<(RowRef, Result<DepthImage, String>)>,
}

/// The suggestion from the gripper trace: an opening still more than `held_width` after the
/// fingers closed means something is between them. Only a suggestion, never a label.
pub fn suggest(a: &Attempt, delta: f64) -> Option<Verdict> {
    let c = *closings(&a.gripper_trace, delta).first()?;
    let end = c.reopen_ns.unwrap_or(u64::MAX);
    // After the fingers settle (the last half of the closed period), before re-opening.
    let closed: Vec<f64> = a
        .gripper_trace
        .iter()
        .filter(|(t, _)| *t > c.begin_ns && *t < end)
        .map(|(_, w)| *w)
        .collect();
    if closed.len() < 2 {
        return None;
    }
    let tail = &closed[closed.len() / 2..];
    let min = tail.iter().cloned().fold(f64::MAX, f64::min);
    Some(if min > HELD_WIDTH {
        Verdict::Success
    } else {
        Verdict::Failure
    })
}

/// A log's review state: its labels from the journal, and the journal's lock (or why labels of it
/// cannot be saved), with what went wrong added to `messages`.
fn log_state(log: Arc<TrialLog>, messages: &mut Vec<String>) -> LogState {
    for w in &log.warnings {
        messages.push(format!("{}: {w}", log.path().display()));
    }
    let (labels, writer, read_only) = match journal::load_log(&log) {
        Ok(loaded) => {
            messages.extend(loaded.warnings);
            match journal::Writer::open(log.path(), &log.fingerprint, messages) {
                Ok(Opened::Writable(mut w)) => {
                    w.rekey(&log.fingerprint, log.file_len());
                    (loaded.labels, Some(w), None)
                }
                Ok(Opened::ReadOnly(h)) => (
                    loaded.labels,
                    None,
                    Some(format!("read-only: labels are being written by {h}")),
                ),
                Err(e) => (loaded.labels, None, Some(format!("read-only: {e}"))),
            }
        }
        Err(e) => (BTreeMap::new(), None, Some(format!("read-only: {e}"))),
    };
    if let Some(r) = &read_only {
        messages.push(format!("{}: {r}", log.path().display()));
    }
    LogState {
        log,
        labels,
        writer,
        read_only,
    }
}

/// One row per attempt of every log, in order.
fn rows_of(logs: &[LogState]) -> Vec<RowRef> {
    logs.iter()
        .enumerate()
        .flat_map(|(l, s)| (0..s.log.attempts.len()).map(move |a| RowRef { log: l, attempt: a }))
        .collect()
}

/// Points of a predicted object cloud the review keeps to draw (see [`App::predicted`]).
pub const DISPLAY_POINTS: usize = 512;
/// Points of the scene around a predicted object the review keeps to draw.
pub const DISPLAY_SCENE_POINTS: usize = 384;

/// Opening (metres) above which a closed gripper is taken to hold something.
pub const HELD_WIDTH: f64 = 0.003;

impl App {
    /// Builds the state; takes each log's journal lock (or opens it read-only) and loads labels.
    pub fn new(logs: Vec<TrialLog>) -> Self {
        Self::shared(logs.into_iter().map(Arc::new).collect())
    }

    /// [`App::new`] of logs that are also shared with others (the inference worker).
    pub fn shared(logs: Vec<Arc<TrialLog>>) -> Self {
        let mut messages = Vec::new();
        let states = logs
            .into_iter()
            .map(|log| log_state(log, &mut messages))
            .collect();
        Self::of_states(states, messages)
    }

    /// Takes in what the background loader opened: counts each towards [`App::loading`], adds
    /// the logs (one refiltering) and lists the failures among the messages. Returns the added
    /// logs with their indices, and the failures.
    pub fn add_loaded(&mut self, items: Vec<Loaded>) -> (Vec<(usize, Arc<TrialLog>)>, Vec<String>) {
        let mut opened = Vec::new();
        let mut failed = Vec::new();
        for item in items {
            self.loading.done += 1;
            match item {
                Loaded::Log(log) => opened.push(Arc::from(log)),
                Loaded::Failed(e) => failed.push(e),
            }
        }
        self.messages.extend(failed.iter().cloned());
        let added = if opened.is_empty() {
            Vec::new()
        } else {
            self.add_logs(opened.clone()).zip(opened).collect()
        };
        (added, failed)
    }

    /// Adds logs opened after the UI started (an archive loading in the background) at the end,
    /// with one refiltering; the selection stays on its row. Returns their indices.
    pub fn add_logs(&mut self, logs: Vec<Arc<TrialLog>>) -> std::ops::Range<usize> {
        let first = self.logs.len();
        for log in logs {
            let state = log_state(log, &mut self.messages);
            let i = self.logs.len();
            self.rows
                .extend((0..state.log.attempts.len()).map(|a| RowRef { log: i, attempt: a }));
            self.logs.push(state);
        }
        self.refilter();
        first..self.logs.len()
    }

    fn of_states(states: Vec<LogState>, messages: Vec<String>) -> Self {
        let rows = rows_of(&states);
        let mut app = App {
            logs: states,
            loading: Loading::default(),
            rows,
            predictions: BTreeMap::new(),
            visible: Vec::new(),
            selected: 0,
            screen: Screen::List,
            filter: Filter::default(),
            input: Input::None,
            help: false,
            quit: false,
            progress: Progress::default(),
            models: Models::default(),
            messages,
            unsaved: Vec::new(),
            undo: Vec::new(),
            redo: Vec::new(),
            depth: None,
        };
        app.refilter();
        app
    }

    pub fn attempt(&self, r: RowRef) -> &Attempt {
        &self.logs[r.log].log.attempts[r.attempt]
    }
    pub fn label(&self, r: RowRef) -> Label {
        self.logs[r.log]
            .labels
            .get(&self.attempt(r).attempt)
            .cloned()
            .unwrap_or_default()
    }
    pub fn prediction(&self, r: RowRef) -> Option<&AttemptReplay> {
        self.predictions.get(&(r.log, r.attempt))
    }
    /// The selected row, if any is visible.
    pub fn current(&self) -> Option<RowRef> {
        self.visible.get(self.selected).map(|i| self.rows[*i])
    }

    /// The true class: the operator's, else the log's ([`stats::true_class`]).
    pub fn true_class(&self, r: RowRef) -> Option<String> {
        stats::true_class(&self.label(r), self.attempt(r))
    }

    /// The outcome counted: the operator's verdict, else the recorded outcome.
    pub fn outcome(&self, r: RowRef) -> Option<(Outcome, Source)> {
        stats::outcome(&self.label(r), self.attempt(r))
    }

    pub fn suggestion(&self, r: RowRef) -> Option<Verdict> {
        suggest(
            self.attempt(r),
            self.logs[r.log].log.topics.gripper.close_delta_m,
        )
    }

    fn matches(&self, r: RowRef) -> bool {
        let f = &self.filter;
        let a = self.attempt(r);
        if f.class
            .as_ref()
            .is_some_and(|c| self.true_class(r).as_ref() != Some(c))
        {
            return false;
        }
        if f.scenario
            .as_ref()
            .is_some_and(|s| a.scenario.as_ref() != Some(s))
        {
            return false;
        }
        let verdict = self.label(r).verdict;
        match f.outcome {
            OutcomeFilter::All => true,
            OutcomeFilter::Unlabelled => verdict.is_none(),
            OutcomeFilter::Success => self.outcome(r).is_some_and(|o| o.0 == Outcome::Success),
            OutcomeFilter::Failure => self.outcome(r).is_some_and(|o| o.0 == Outcome::Failure),
        }
    }

    fn refilter(&mut self) {
        let keep = self.current();
        self.visible = (0..self.rows.len())
            .filter(|i| self.matches(self.rows[*i]))
            .collect();
        self.selected = keep
            .and_then(|k| self.visible.iter().position(|i| self.rows[*i] == k))
            .unwrap_or(0);
        if self.selected >= self.visible.len() {
            self.selected = self.visible.len().saturating_sub(1);
        }
    }

    /// Sets a row's label: journaled first, then applied. Read-only logs refuse.
    fn set_label(&mut self, r: RowRef, label: Label, record_undo: bool) -> bool {
        let n = self.attempt(r).attempt;
        let before = self.label(r);
        if before == label {
            return false;
        }
        let state = &mut self.logs[r.log];
        let Some(writer) = state.writer.as_mut() else {
            let why = format!(
                "{}: the label was not saved ({})",
                state.log.path().display(),
                state.read_only.as_deref().unwrap_or("read-only")
            );
            self.messages.push(why.clone());
            self.unsaved.push(why);
            return false;
        };
        if let Err(e) = writer.append(n, &label) {
            let e = e.to_string();
            self.messages.push(e.clone());
            self.unsaved.push(e.clone());
            state.read_only = Some(e);
            return false;
        }
        state.read_only = None;
        if label.is_empty() {
            state.labels.remove(&n);
        } else {
            state.labels.insert(n, label);
        }
        if record_undo {
            self.undo.push((r, before));
            self.redo.clear();
        }
        true
    }

    fn edit(&mut self, f: impl FnOnce(&mut Label)) {
        if let Some(r) = self.current() {
            let mut l = self.label(r);
            f(&mut l);
            self.set_label(r, l, true);
            self.refilter();
        }
    }

    /// All statistics over every row.
    pub fn summary(&self) -> Summary {
        let rows: Vec<Row> = self
            .rows
            .iter()
            .map(|r| Row {
                true_class: self.true_class(*r),
                predicted_class: self.prediction(*r).and_then(|p| p.predicted_class.clone()),
                scenario: self.attempt(*r).scenario.clone(),
                outcome: self.outcome(*r),
            })
            .collect();
        let classes: Vec<String> = CLASSES.iter().map(|c| c.to_string()).collect();
        stats::summarise(&rows, &classes)
    }

    fn move_to(&mut self, i: usize) {
        if !self.visible.is_empty() {
            self.selected = i.min(self.visible.len() - 1);
        }
    }

    /// The eight classes, then any other true class the logs or labels name (the class picker's list).
    pub fn all_classes(&self) -> Vec<String> {
        let mut v: Vec<String> = CLASSES.iter().map(|c| c.to_string()).collect();
        for r in &self.rows {
            if let Some(c) = self.true_class(*r)
                && !v.contains(&c)
            {
                v.push(c);
            }
        }
        v
    }

    /// Applies an action.
    pub fn apply(&mut self, action: Action) {
        use Action::*;
        match action {
            Quit => self.quit = true,
            NextModel => self.next_model(),
            Next => self.move_to(self.selected + 1),
            Previous => self.move_to(self.selected.saturating_sub(1)),
            NextUnlabelled => self.next_unlabelled(),
            Select(i) => self.move_to(i),
            Open => self.screen = Screen::Attempt,
            Back => {
                if self.help {
                    self.help = false;
                } else {
                    self.screen = Screen::List;
                }
            }
            Show(s) => self.screen = s,
            CycleScreen => {
                self.screen = match self.screen {
                    Screen::List => Screen::Attempt,
                    Screen::Attempt => Screen::Stats,
                    Screen::Stats => Screen::List,
                }
            }
            Mark(v) => self.edit(|l| l.verdict = Some(v)),
            ClearVerdict => self.edit(|l| l.verdict = None),
            AcceptSuggestion => {
                if let Some(v) = self.current().and_then(|r| self.suggestion(r)) {
                    self.edit(|l| l.verdict = Some(v));
                }
            }
            StartClass => self.start_class(),
            StartNote => {
                if let Some(r) = self.current() {
                    self.input = Input::Note(self.label(r).note.unwrap_or_default());
                }
            }
            InputChar(c) => self.input_char(c),
            InputBackspace => {
                if let Input::Note(s) = &mut self.input {
                    s.pop();
                }
            }
            InputUp => self.step_class(false),
            InputDown => self.step_class(true),
            InputConfirm => self.confirm_input(),
            InputCancel => self.input = Input::None,
            Undo => self.step_history(true),
            Redo => self.step_history(false),
            CycleOutcomeFilter => {
                self.filter.outcome = self.filter.outcome.next();
                self.refilter();
            }
            CycleClassFilter => self.cycle_class_filter(),
            CycleScenarioFilter => {
                self.filter.scenario = match self.filter.scenario.as_deref() {
                    None => Some("isolated".into()),
                    Some("isolated") => Some("pile".into()),
                    _ => None,
                };
                self.refilter();
            }
            ToggleHelp => self.help = !self.help,
            Export => self.export(),
            Resize => {}
        }
    }

    /// Selects the next visible row without a verdict, wrapping round.
    fn next_unlabelled(&mut self) {
        let n = self.visible.len();
        if let Some(k) = (1..=n)
            .map(|d| (self.selected + d) % n.max(1))
            .find(|k| self.label(self.rows[self.visible[*k]]).verdict.is_none())
        {
            self.selected = k;
        }
    }

    /// Opens the class picker on the selected attempt's true class.
    fn start_class(&mut self) {
        if let Some(r) = self.current() {
            let classes = self.all_classes();
            let at = self
                .true_class(r)
                .and_then(|c| classes.iter().position(|x| *x == c))
                .unwrap_or(0);
            self.input = Input::Class(at);
        }
    }

    /// A character typed into the note, or a class's number in the picker (which picks it).
    fn input_char(&mut self, c: char) {
        match &mut self.input {
            Input::Note(s) => s.push(c),
            Input::Class(_) => {
                if let Some(d) = c
                    .to_digit(10)
                    .filter(|d| (1..=self.all_classes().len() as u32).contains(d))
                {
                    self.input = Input::Class(d as usize - 1);
                    self.confirm_input();
                }
            }
            Input::None => {}
        }
    }

    /// Moves the class picker one class down (`down`) or up, wrapping round.
    fn step_class(&mut self, down: bool) {
        let n = self.all_classes().len();
        if let Input::Class(i) = &mut self.input {
            *i = if down { (*i + 1) % n } else { (*i + n - 1) % n };
        }
    }

    /// Takes the note or the picked class as the selected attempt's.
    fn confirm_input(&mut self) {
        match std::mem::replace(&mut self.input, Input::None) {
            Input::Note(s) => {
                let note = s.trim().to_string();
                self.edit(|l| l.note = (!note.is_empty()).then_some(note));
            }
            Input::Class(i) => {
                let class = self.all_classes()[i].clone();
                self.edit(|l| l.true_class = Some(class));
            }
            Input::None => {}
        }
    }

    /// Undoes the last change (`undo`) or redoes the last undone one: the label goes back
    /// (journaled like any change) and the one it replaces onto the other stack.
    fn step_history(&mut self, undo: bool) {
        let from = if undo { &mut self.undo } else { &mut self.redo };
        if let Some((r, label)) = from.pop() {
            let now = self.label(r);
            if self.set_label(r, label, false) {
                if undo { &mut self.redo } else { &mut self.undo }.push((r, now));
            }
            self.refilter();
        }
    }

    /// Filters the list by the next class (after the last, none).
    fn cycle_class_filter(&mut self) {
        let classes = self.all_classes();
        self.filter.class = match &self.filter.class {
            None => classes.first().cloned(),
            Some(c) => classes
                .iter()
                .position(|x| x == c)
                .and_then(|i| classes.get(i + 1))
                .cloned(),
        };
        self.refilter();
    }

    /// Writes the labels of the selected row's log into a copy of its MCAP (a metadata record).
    fn export(&mut self) {
        let Some(r) = self.current() else { return };
        let state = &self.logs[r.log];
        let out = super::export::default_path(state.log.path());
        match super::export::write(
            state.log.path(),
            &state.labels,
            &state.log.fingerprint,
            &out,
        ) {
            Ok(n) => self
                .messages
                .push(format!("exported {n} labels into {}", out.display())),
            Err(e) => self.messages.push(format!("export failed: {e}")),
        }
    }

    /// A prediction from the worker.
    /// Takes log `i` as it now is (a followed log that grew): its new attempts get rows, labels
    /// go on being written to its journal under its new fingerprint. Returns the attempts that
    /// have ended since, for the worker to replay.
    pub fn replace_log(&mut self, i: usize, log: Arc<TrialLog>) -> Vec<usize> {
        let old = &self.logs[i].log;
        let ended: Vec<usize> = (0..log.attempts.len())
            .filter(|&ai| {
                !log.attempts[ai].in_progress && old.attempts.get(ai).is_none_or(|b| b.in_progress)
            })
            .collect();
        if let Some(w) = &mut self.logs[i].writer {
            w.rekey(&log.fingerprint, log.file_len());
        }
        self.logs[i].log = log;
        self.rows = rows_of(&self.logs);
        if self.depth.as_ref().is_some_and(|(r, _)| r.log == i) {
            self.depth = None;
        }
        self.refilter();
        ended
    }

    /// Takes in a replayed attempt. Its object cloud is kept for display only, so at most
    /// [`DISPLAY_POINTS`] of it (every n-th point, with its fitness), and of the scene around
    /// it [`DISPLAY_SCENE_POINTS`]: an archive's 10,000 predictions would otherwise hold
    /// hundreds of MB of clouds.
    pub fn predicted(&mut self, log: usize, attempt: usize, p: AttemptReplay) {
        self.predicted_by(self.models.shown, log, attempt, p);
    }

    /// [`App::predicted`] by model `model` (its index among the `--model`s): shown at once when it
    /// is the shown model, else kept for [`App::next_model`].
    pub fn predicted_by(&mut self, model: usize, log: usize, attempt: usize, mut p: AttemptReplay) {
        if p.fitness.len() == p.points.len() {
            p.points = crate::replay::thin(&p.points, DISPLAY_POINTS);
            p.fitness = crate::replay::thin(&p.fitness, DISPLAY_POINTS);
        }
        p.scene = crate::replay::thin(&p.scene, DISPLAY_SCENE_POINTS);
        if model == self.models.shown {
            self.predictions.insert((log, attempt), p);
            self.progress.done = self.predictions.len();
        } else {
            let m = &mut self.models;
            if m.stashed.len() <= model {
                m.stashed.resize_with(model + 1, BTreeMap::new);
            }
            m.stashed[model].insert((log, attempt), p);
        }
    }

    /// Model `model` has loaded, as `name`.
    pub fn model_loaded(&mut self, model: usize, name: String) {
        let m = &mut self.models;
        if m.names.len() <= model {
            m.names.resize(model + 1, None);
        }
        m.names[model] = Some(name);
    }

    /// The name of the model whose predictions are shown, once it has loaded.
    pub fn shown_model(&self) -> Option<&str> {
        self.models.names.get(self.models.shown)?.as_deref()
    }

    /// Shows the next model's predictions (of those that have loaded, in `--model` order); the
    /// labels, the selection and the filters stay. Nothing happens with one model.
    pub fn next_model(&mut self) {
        let n = self.models.names.len();
        if n < 2 {
            return;
        }
        let m = &mut self.models;
        if m.stashed.len() < n {
            m.stashed.resize_with(n, BTreeMap::new);
        }
        let shown = m.shown;
        std::mem::swap(&mut self.predictions, &mut m.stashed[shown]);
        m.shown = (shown + 1) % n;
        std::mem::swap(&mut self.predictions, &mut m.stashed[m.shown]);
        self.progress.done = self.predictions.len();
    }

    /// Decodes the selected attempt's depth frame once per selection.
    pub fn load_depth(&mut self) {
        let Some(r) = self.current() else { return };
        if self.depth.as_ref().is_some_and(|(at, _)| *at == r) {
            return;
        }
        let state = &self.logs[r.log];
        let d = state
            .log
            .depth_image(&state.log.attempts[r.attempt])
            .map_err(|e| e.to_string());
        self.depth = Some((r, d));
    }
}
