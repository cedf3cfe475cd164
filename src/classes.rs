//! The eight shape classes of the paper, in the order the model's class capsules use: the one
//! list the simulator, the dataset, the review UI and the reports name classes by.

/// The shape classes, in the order the model's class capsules use.
pub const CLASSES: [&str; 8] = [
    "box",
    "vertical_cylinder",
    "horizontal_cylinder",
    "sphere",
    "cutlery",
    "flat",
    "mug",
    "bowl",
];

/// Index of a class name in [`CLASSES`].
pub fn class_index(name: &str) -> Option<usize> {
    CLASSES.iter().position(|c| *c == name)
}
