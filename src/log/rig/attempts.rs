//! Splitting a trial log into grasp attempts: from the contract's events when the log has them,
//! otherwise from the gripper's close/open cycles in the joint states. Pure functions over
//! time-stamped streams, so every rule here is unit-tested without a file.

use super::events::Event;
pub use crate::log::types::SegmentedBy;
use crate::log::types::{ExecutedGrasp, ObjectTruth, Outcome};

/// The time span and recorded facts of one attempt, before frames are attached to it.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    pub attempt: u32,
    pub start_ns: u64,
    pub end_ns: u64,
    /// When the grasp was executed: the `grasp` event, else the moment the gripper began closing.
    pub grasp_ns: Option<u64>,
    pub scenario: Option<String>,
    pub objects: Vec<ObjectTruth>,
    pub grasp: Option<ExecutedGrasp>,
    pub outcome: Option<Outcome>,
    pub object_id: Option<String>,
    pub segmented_by: SegmentedBy,
    /// Ends at the log's end because no end was seen (no `attempt_end`, no re-open yet): in
    /// progress while the log is still being recorded.
    pub open_ended: bool,
}

/// One gripper closing found in a width trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closing {
    /// Last sample at the opening before the close (when closing began).
    pub begin_ns: u64,
    /// First sample clearly re-opened after it, if the trace re-opens.
    pub reopen_ns: Option<u64>,
}

/// Finds close/re-open cycles with a hysteresis of `delta` metres: a close is a drop of more than
/// `delta` below the running maximum; a re-open is a rise of more than `delta` above the running
/// minimum since the close.
pub fn closings(trace: &[(u64, f64)], delta: f64) -> Vec<Closing> {
    let mut out = Vec::new();
    let Some(&(t0, w0)) = trace.first() else {
        return out;
    };
    let (mut peak, mut peak_t) = (w0, t0);
    let mut closed: Option<(u64, f64)> = None; // (begin, running min)
    for &(t, w) in trace {
        match &mut closed {
            None => {
                if w >= peak {
                    peak = w;
                    peak_t = t;
                } else if w < peak - delta {
                    closed = Some((peak_t, w));
                }
            }
            Some((begin, min)) => {
                if w < *min {
                    *min = w;
                } else if w > *min + delta {
                    out.push(Closing {
                        begin_ns: *begin,
                        reopen_ns: Some(t),
                    });
                    closed = None;
                    peak = w;
                    peak_t = t;
                }
            }
        }
    }
    if let Some((begin, _)) = closed {
        out.push(Closing {
            begin_ns: begin,
            reopen_ns: None,
        });
    }
    out
}

/// Attempts from the gripper trace alone: each attempt runs from the previous re-open (or the
/// log's start) to its own re-open (or the log's end).
pub fn from_gripper(trace: &[(u64, f64)], delta: f64, log_start: u64, log_end: u64) -> Vec<Window> {
    let mut start = log_start;
    closings(trace, delta)
        .into_iter()
        .enumerate()
        .map(|(i, c)| {
            let end = c.reopen_ns.unwrap_or(log_end);
            let w = Window {
                attempt: i as u32 + 1,
                start_ns: start,
                end_ns: end,
                grasp_ns: Some(c.begin_ns),
                scenario: None,
                objects: Vec::new(),
                grasp: None,
                outcome: None,
                object_id: None,
                segmented_by: SegmentedBy::Gripper,
                open_ended: c.reopen_ns.is_none(),
            };
            start = end;
            w
        })
        .collect()
}

/// Attempts from events (sorted by time). Returns the windows and warnings about events that do
/// not fit (a grasp or end without a start, a start never ended).
pub fn from_events(
    events: &[(u64, Event)],
    trace: &[(u64, f64)],
    delta: f64,
    log_end: u64,
) -> (Vec<Window>, Vec<String>) {
    let mut windows: Vec<Window> = Vec::new();
    let mut warnings = Vec::new();
    let mut open: Option<usize> = None;
    for (t, e) in events {
        match e {
            Event::AttemptStart {
                attempt,
                scenario,
                objects,
                ..
            } => {
                if let Some(i) = open.take() {
                    warnings.push(format!(
                        "attempt {} has no attempt_end; it ends where attempt {attempt} starts",
                        windows[i].attempt
                    ));
                    windows[i].end_ns = *t;
                    windows[i].open_ended = false;
                }
                if let Some(s) = scenario
                    .as_deref()
                    .filter(|s| !matches!(*s, "isolated" | "pile"))
                {
                    warnings.push(format!(
                        "attempt {attempt}: unknown scenario {s:?} (expected isolated or pile)"
                    ));
                }
                if windows.iter().any(|w| w.attempt == *attempt) {
                    warnings.push(format!("attempt number {attempt} is used twice"));
                }
                windows.push(Window {
                    attempt: *attempt,
                    start_ns: *t,
                    end_ns: log_end,
                    grasp_ns: None,
                    scenario: scenario.clone(),
                    objects: objects.clone(),
                    grasp: None,
                    outcome: None,
                    object_id: None,
                    segmented_by: SegmentedBy::Events,
                    open_ended: true,
                });
                open = Some(windows.len() - 1);
            }
            Event::Grasp { attempt, grasp } => {
                match open.filter(|i| windows[*i].attempt == *attempt) {
                    Some(i) => {
                        windows[i].grasp_ns = Some(*t);
                        windows[i].grasp = Some(grasp.clone());
                    }
                    None => warnings.push(format!(
                        "grasp event for attempt {attempt} outside that attempt; ignored"
                    )),
                }
            }
            Event::AttemptEnd {
                attempt,
                outcome,
                object_id,
                ..
            } => match open.filter(|i| windows[*i].attempt == *attempt) {
                Some(i) => {
                    windows[i].end_ns = *t;
                    windows[i].open_ended = false;
                    windows[i].outcome = *outcome;
                    windows[i].object_id = object_id.clone();
                    open = None;
                }
                None => warnings.push(format!(
                    "attempt_end for attempt {attempt} without its attempt_start; ignored"
                )),
            },
        }
    }
    if let Some(i) = open {
        warnings.push(format!(
            "attempt {} has no attempt_end; it runs to the end of the log",
            windows[i].attempt
        ));
    }
    // Without a grasp event, the grasp time is when the gripper began closing inside the window.
    for w in &mut windows {
        if w.grasp_ns.is_none() {
            let inside: Vec<(u64, f64)> = trace
                .iter()
                .copied()
                .filter(|(t, _)| *t >= w.start_ns && *t <= w.end_ns)
                .collect();
            w.grasp_ns = closings(&inside, delta).first().map(|c| c.begin_ns);
        }
    }
    (windows, warnings)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Map;

    /// Open at 0.08, close onto an object (0.03), lift, re-open; twice; then close onto nothing.
    fn trace() -> Vec<(u64, f64)> {
        let widths = [
            0.08, 0.08, 0.0801, 0.06, 0.03, 0.03, 0.031, 0.08, 0.08, 0.079, 0.04, 0.03, 0.06, 0.08,
            0.08, 0.0,
        ];
        widths
            .iter()
            .enumerate()
            .map(|(i, w)| (i as u64 * 10, *w))
            .collect()
    }

    #[test]
    fn gripper_cycles_become_attempts() {
        let w = from_gripper(&trace(), 0.005, 0, 200);
        assert_eq!(w.len(), 3);
        assert_eq!(
            (w[0].start_ns, w[0].grasp_ns, w[0].end_ns),
            (0, Some(20), 70)
        );
        assert_eq!(
            (w[1].start_ns, w[1].grasp_ns, w[1].end_ns),
            (70, Some(80), 120)
        );
        assert_eq!((w[2].grasp_ns, w[2].end_ns), (Some(140), 200));
        assert!(w.iter().all(|w| w.segmented_by == SegmentedBy::Gripper));
    }

    #[test]
    fn jitter_below_the_hysteresis_is_not_a_grasp() {
        let t: Vec<(u64, f64)> = (0..100)
            .map(|i| (i, 0.08 + 0.002 * ((i % 3) as f64 - 1.0)))
            .collect();
        assert!(closings(&t, 0.005).is_empty());
        assert!(closings(&[], 0.005).is_empty());
    }

    fn start(n: u32) -> Event {
        Event::AttemptStart {
            attempt: n,
            scenario: Some("isolated".into()),
            objects: vec![],
            extra: Map::new(),
        }
    }
    fn end(n: u32) -> Event {
        Event::AttemptEnd {
            attempt: n,
            outcome: Some(Outcome::Success),
            object_id: None,
            extra: Map::new(),
        }
    }

    #[test]
    fn events_define_windows_and_fall_back_to_the_gripper_for_grasp_time() {
        let g = ExecutedGrasp {
            frame: "base_link".into(),
            position: [0.0; 3],
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            width: 0.05,
        };
        let ev = vec![
            (0, start(1)),
            (
                25,
                Event::Grasp {
                    attempt: 1,
                    grasp: g.clone(),
                },
            ),
            (65, end(1)),
            (70, start(2)),
            (125, end(2)),
            (130, end(9)),
        ];
        let (w, warn) = from_events(&ev, &trace(), 0.005, 200);
        assert_eq!(w.len(), 2);
        assert_eq!(
            (w[0].grasp_ns, w[0].end_ns, w[0].outcome),
            (Some(25), 65, Some(Outcome::Success))
        );
        assert_eq!(w[0].grasp.as_ref(), Some(&g));
        assert_eq!(w[1].grasp_ns, Some(80));
        assert_eq!(warn.len(), 1, "{warn:?}");
        assert!(warn[0].contains("attempt 9"));
    }

    #[test]
    fn unterminated_attempts_are_closed_and_reported() {
        let (w, warn) = from_events(&[(0, start(1)), (50, start(2))], &[], 0.005, 99);
        assert_eq!((w[0].end_ns, w[1].end_ns), (50, 99));
        assert_eq!(warn.len(), 2);
        assert_eq!(w[0].grasp_ns, None);
    }
}
