//! The trial events of the contract: one JSON object per message on the events topic, carried as
//! a ROS 2 `std_msgs/msg/String` or on a channel whose message encoding is `json`.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::log::types::DecodeError;
pub use crate::log::types::{ExecutedGrasp, ObjectTruth, Outcome};

/// One event. Fields the contract does not name are kept in `extra` and otherwise ignored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    AttemptStart {
        attempt: u32,
        #[serde(default)]
        scenario: Option<String>,
        #[serde(default)]
        objects: Vec<ObjectTruth>,
        #[serde(flatten)]
        extra: Map<String, Value>,
    },
    Grasp {
        attempt: u32,
        #[serde(flatten)]
        grasp: ExecutedGrasp,
    },
    AttemptEnd {
        attempt: u32,
        #[serde(default)]
        outcome: Option<Outcome>,
        #[serde(default)]
        object_id: Option<String>,
        #[serde(flatten)]
        extra: Map<String, Value>,
    },
}

/// What parsing one event message gave.
#[derive(Debug, Clone, PartialEq)]
pub enum Parsed {
    Event(Event),
    /// A well-formed object with an `event` name the contract does not define.
    Unknown(String),
}

/// Parses one event from its JSON text.
pub fn parse(text: &str) -> Result<Parsed, DecodeError> {
    let value: Value =
        serde_json::from_str(text).map_err(|e| DecodeError::Invalid(format!("not JSON: {e}")))?;
    let name = value
        .get("event")
        .and_then(Value::as_str)
        .ok_or_else(|| DecodeError::Invalid("JSON object has no string field \"event\"".into()))?
        .to_string();
    if !matches!(name.as_str(), "attempt_start" | "grasp" | "attempt_end") {
        return Ok(Parsed::Unknown(name));
    }
    let event: Event = serde_json::from_value(value)
        .map_err(|e| DecodeError::Invalid(format!("{name} event: {e}")))?;
    if let Event::Grasp { grasp, .. } = &event {
        let finite = grasp
            .position
            .iter()
            .chain(&grasp.orientation_xyzw)
            .all(|v| v.is_finite());
        if !finite || !grasp.width.is_finite() {
            return Err(DecodeError::Invalid(
                "grasp event has a non-finite pose or width".into(),
            ));
        }
    }
    Ok(Parsed::Event(event))
}

impl Event {
    pub fn attempt(&self) -> u32 {
        match self {
            Event::AttemptStart { attempt, .. }
            | Event::Grasp { attempt, .. }
            | Event::AttemptEnd { attempt, .. } => *attempt,
        }
    }
    /// The event as the one-line JSON the contract specifies.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("events serialise")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contract_events_parse_and_keep_unknown_fields() {
        let e = parse(r#"{"event":"attempt_start","attempt":3,"scenario":"pile","objects":[{"id":"mug_02","class":"mug","mass":0.3}],"operator":"kim"}"#).unwrap();
        let Parsed::Event(Event::AttemptStart {
            attempt,
            scenario,
            objects,
            extra,
        }) = e
        else {
            panic!()
        };
        assert_eq!((attempt, scenario.as_deref()), (3, Some("pile")));
        assert_eq!(objects[0].class, "mug");
        assert_eq!(objects[0].extra["mass"], 0.3);
        assert_eq!(extra["operator"], "kim");
        let g = parse(r#"{"event":"grasp","attempt":3,"frame":"base_link","position":[0.5,0,0.1],"orientation_xyzw":[0,0,0,1],"width":0.04}"#).unwrap();
        assert!(matches!(g, Parsed::Event(Event::Grasp { attempt: 3, .. })));
        let end = parse(r#"{"event":"attempt_end","attempt":3,"outcome":null,"object_id":null}"#)
            .unwrap();
        assert!(matches!(
            end,
            Parsed::Event(Event::AttemptEnd { outcome: None, .. })
        ));
    }

    #[test]
    fn round_trip_through_json() {
        let e = Event::AttemptEnd {
            attempt: 1,
            outcome: Some(Outcome::Success),
            object_id: Some("a".into()),
            extra: Map::new(),
        };
        assert_eq!(parse(&e.to_json()).unwrap(), Parsed::Event(e));
    }

    #[test]
    fn bad_events_say_why() {
        assert!(parse("{").unwrap_err().to_string().contains("not JSON"));
        assert!(
            parse(r#"{"attempt":1}"#)
                .unwrap_err()
                .to_string()
                .contains("\"event\"")
        );
        assert!(
            parse(r#"{"event":"grasp","attempt":1}"#)
                .unwrap_err()
                .to_string()
                .contains("grasp event")
        );
        assert_eq!(
            parse(r#"{"event":"pause"}"#).unwrap(),
            Parsed::Unknown("pause".into())
        );
        assert!(parse(r#"{"event":"attempt_end","attempt":1,"outcome":"maybe"}"#).is_err());
    }
}
