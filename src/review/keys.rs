//! Keys and mouse to [`Action`]s, depending on what is being entered. The help overlay lists
//! [`BINDINGS`], so the two cannot drift apart.

use ratatui::crossterm::event::{
    Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers, MouseButton, MouseEventKind,
};

use super::app::{Action, App, Input, Screen};
use crate::labels::journal::Verdict;

/// Every binding outside text entry: (keys, what it does).
pub const BINDINGS: &[(&str, &str)] = &[
    ("j / Down", "next attempt"),
    ("k / Up", "previous attempt"),
    ("n", "next unlabelled attempt"),
    ("Enter", "open the attempt view"),
    ("Esc", "back to the list / close help"),
    ("1 2 3 / Tab", "list, attempt view, statistics"),
    ("s", "label: success"),
    ("f", "label: failure"),
    ("x", "label: skip (not counted)"),
    ("a", "accept the suggested outcome"),
    ("Backspace", "clear the outcome label"),
    ("c", "set the true class (1-8 or arrows, Enter)"),
    ("t", "add or edit a note (Enter saves, Esc cancels)"),
    ("u", "undo"),
    ("r / Ctrl-r", "redo"),
    ("v", "filter by outcome: all, unlabelled, success, failure"),
    ("C", "filter by true class"),
    ("S", "filter by scenario"),
    ("E", "export labels into a copy of the log"),
    ("m", "next model's predictions (--model A --model B)"),
    ("?", "help"),
    ("q", "quit"),
    ("mouse", "click a row to select, wheel to move"),
];

/// The action for an input event, if any. `list_top` is the screen row of the list's first
/// entry and `list_offset` the index shown there (for mouse clicks).
pub fn action(app: &App, event: &Event, list_top: u16, list_offset: usize) -> Option<Action> {
    match event {
        Event::Resize(..) => Some(Action::Resize),
        Event::Mouse(m) => match m.kind {
            MouseEventKind::ScrollDown => Some(Action::Next),
            MouseEventKind::ScrollUp => Some(Action::Previous),
            MouseEventKind::Down(MouseButton::Left)
                if app.screen == Screen::List && m.row >= list_top =>
            {
                Some(Action::Select(list_offset + (m.row - list_top) as usize))
            }
            _ => None,
        },
        Event::Key(k) if k.kind != KeyEventKind::Release => key(app, k),
        _ => None,
    }
}

fn key(app: &App, k: &KeyEvent) -> Option<Action> {
    use Action::*;
    let ctrl = k.modifiers.contains(KeyModifiers::CONTROL);
    match &app.input {
        Input::Note(_) => {
            return match k.code {
                KeyCode::Enter => Some(InputConfirm),
                KeyCode::Esc => Some(InputCancel),
                KeyCode::Backspace => Some(InputBackspace),
                KeyCode::Char(c) if !ctrl => Some(InputChar(c)),
                _ => None,
            };
        }
        Input::Class(_) => {
            return match k.code {
                KeyCode::Enter => Some(InputConfirm),
                KeyCode::Esc => Some(InputCancel),
                KeyCode::Up | KeyCode::Char('k') => Some(InputUp),
                KeyCode::Down | KeyCode::Char('j') => Some(InputDown),
                KeyCode::Char(c) => Some(InputChar(c)),
                _ => None,
            };
        }
        Input::None => {}
    }
    Some(match k.code {
        KeyCode::Char('c') if ctrl => Quit,
        KeyCode::Char('r') if ctrl => Redo,
        KeyCode::Char('q') => Quit,
        KeyCode::Char('j') | KeyCode::Down => Next,
        KeyCode::Char('k') | KeyCode::Up => Previous,
        KeyCode::Char('n') => NextUnlabelled,
        KeyCode::Enter => Open,
        KeyCode::Esc => Back,
        KeyCode::Tab => CycleScreen,
        KeyCode::Char('1') => Show(Screen::List),
        KeyCode::Char('2') => Show(Screen::Attempt),
        KeyCode::Char('3') => Show(Screen::Stats),
        KeyCode::Char('s') => Mark(Verdict::Success),
        KeyCode::Char('f') => Mark(Verdict::Failure),
        KeyCode::Char('x') => Mark(Verdict::Skip),
        KeyCode::Char('a') => AcceptSuggestion,
        KeyCode::Backspace => ClearVerdict,
        KeyCode::Char('c') => StartClass,
        KeyCode::Char('t') => StartNote,
        KeyCode::Char('u') => Undo,
        KeyCode::Char('r') => Redo,
        KeyCode::Char('v') => CycleOutcomeFilter,
        KeyCode::Char('C') => CycleClassFilter,
        KeyCode::Char('S') => CycleScenarioFilter,
        KeyCode::Char('E') => Export,
        KeyCode::Char('m') => NextModel,
        KeyCode::Char('?') => ToggleHelp,
        _ => return None,
    })
}
