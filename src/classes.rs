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

/// Default density of each class's objects (kg/m^3, in [`CLASSES`] order), for the mass the
/// execution test's grip must hold (`docs/simulation.md#mass`): the density of the material the
/// simulated mesh is made of (a mug's and a bowl's meshes are their walls; a box's, a can's and a
/// ball's are their whole volume). The values, from the masses and sizes of common objects:
///
/// - `box`: 400, a packed food or tea box (a 0.5 kg box of 6 x 10 x 20 cm is 420);
/// - `vertical_cylinder`, `horizontal_cylinder`: 800, a filled drink can or bottle (a 330 ml
///   can of 350 g and 66 x 115 mm is 890; a half-full bottle less);
/// - `sphere`: 800, a fruit (apples float in water: 0.75-0.85 g/cm^3);
/// - `cutlery`: 7900, stainless steel (7.75-8.05 g/cm^3);
/// - `flat`: 1200, between a book (0.7-0.8 g/cm^3, paper) and a stoneware plate's wall (2.3);
/// - `mug`, `bowl`: 2400, porcelain and stoneware (2.3-2.5 g/cm^3).
///
/// A catalogue object may give its own `density` or `mass` (`sim::objects::load_catalog`).
pub const DENSITY: [f32; 8] = [400.0, 800.0, 800.0, 800.0, 7900.0, 1200.0, 2400.0, 2400.0];

/// The default density of a class (kg/m^3, [`DENSITY`]); `None` for an unknown class.
pub fn density(class: &str) -> Option<f32> {
    class_index(class).map(|i| DENSITY[i])
}

/// Mass per volume of an object's bounding box, per class (kg/m^3, in [`CLASSES`] order): what
/// the observed-scene judge weighs an object by from the extent it sees (`grasp::observed`). The
/// built-in catalogue's objects at [`DENSITY`] (a unit test checks these against it): a mug's or a
/// bowl's box is mostly air, a can's mostly can.
pub const BULK_DENSITY: [f32; 8] = [400.0, 620.0, 620.0, 410.0, 4900.0, 550.0, 400.0, 350.0];

/// [`BULK_DENSITY`] when the class is not known: the built-in catalogue's mass over its objects'
/// bounding boxes, all classes together.
pub const BULK_DENSITY_ANY: f32 = 490.0;
