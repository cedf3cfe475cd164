//! The user's cache folders for graspcaps: where the attempt index of a log whose folder cannot
//! be written, and the embedded model's copy, live.

use std::path::PathBuf;

/// The cache folders, in the order to try them: `$XDG_CACHE_HOME/graspcaps`, then
/// `~/.cache/graspcaps` (those whose variable is set).
pub fn dirs() -> Vec<PathBuf> {
    [
        std::env::var_os("XDG_CACHE_HOME").map(PathBuf::from),
        std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")),
    ]
    .into_iter()
    .flatten()
    .map(|d| d.join("graspcaps"))
    .collect()
}
