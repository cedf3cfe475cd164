//! rosbag2 bag folders: which MCAP files make up one log, in order.
//!
//! `ros2 bag record -o NAME` writes the folder `NAME/` with `NAME_0.mcap`, `NAME_1.mcap`, ...
//! (split by size or duration) and, when the recording is closed, `metadata.yaml`, whose
//! `rosbag2_bagfile_information.relative_file_paths` lists the files in order. Such a folder is one
//! log, read as one time line. A folder without `metadata.yaml` (a crashed or still running
//! recording) is a bag when every `.mcap` in it is named `NAME_N.mcap` after the folder; its files
//! are then taken in the order of N, with a warning. Any other folder is not a bag: it is a folder
//! of separate logs (such as `trials/`).

use std::path::{Component, Path, PathBuf};

use crate::log::types::{DecodeError, LogError};

/// The files of a bag folder and what was noticed finding them.
#[derive(Debug, Clone, PartialEq)]
pub struct Bag {
    pub files: Vec<PathBuf>,
    pub warnings: Vec<String>,
}

/// Whether `dir` is a bag folder (module doc).
pub fn is_bag(dir: &Path) -> bool {
    dir.is_dir() && (dir.join("metadata.yaml").is_file() || numbered_splits(dir).is_some())
}

/// The `.mcap` files of `dir` when all are named `NAME_N.mcap` after the folder, by N.
fn numbered_splits(dir: &Path) -> Option<Vec<PathBuf>> {
    let name = dir.file_name()?.to_str()?.to_string();
    let mut found = Vec::new();
    for e in std::fs::read_dir(dir).ok()?.flatten() {
        let p = e.path();
        if p.extension().is_none_or(|x| x != "mcap") {
            continue;
        }
        let stem = p.file_stem()?.to_str()?;
        let n: u64 = stem.strip_prefix(&name)?.strip_prefix('_')?.parse().ok()?;
        found.push((n, p));
    }
    if found.is_empty() {
        return None;
    }
    found.sort();
    Some(found.into_iter().map(|(_, p)| p).collect())
}

/// The logs named on the command line: a file, a rosbag2 bag folder (one log), or a folder of
/// logs (its `.mcap` files and bag folders, in name order).
pub fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, LogError> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() && !is_bag(p) {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| LogError::new(p, format!("cannot list directory: {e}")))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    (f.is_file() && f.extension().is_some_and(|x| x == "mcap")) || is_bag(f)
                })
                .collect();
            if found.is_empty() {
                return Err(LogError::new(
                    p,
                    "no .mcap files or rosbag2 folders in this directory",
                ));
            }
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// The files of bag folder `dir`, in order.
pub fn files(dir: &Path) -> Result<Bag, LogError> {
    let meta = dir.join("metadata.yaml");
    if !meta.is_file() {
        let files = numbered_splits(dir).ok_or_else(|| {
            LogError::new(
                dir,
                "not a rosbag2 folder: no metadata.yaml and no NAME_N.mcap files",
            )
        })?;
        return Ok(Bag {
            warnings: vec![format!(
                "no metadata.yaml (the recording may have crashed or still be running): reading its {} .mcap files in name order",
                files.len()
            )],
            files,
        });
    }
    let err = |problem: String| LogError::new(&meta, problem);
    // A metadata file is a few KB; a huge one is not one.
    let size = std::fs::metadata(&meta)
        .map_err(|e| err(format!("cannot read: {e}")))?
        .len();
    if size > 16 << 20 {
        return Err(err(format!(
            "{size} bytes is too large for a bag's metadata"
        )));
    }
    let text = std::fs::read_to_string(&meta).map_err(|e| err(format!("cannot read: {e}")))?;
    let listed = relative_file_paths(&text).map_err(|e| err(e.to_string()))?;
    let mut warnings = Vec::new();
    let mut files = Vec::new();
    for rel in listed {
        let p = Path::new(&rel);
        // Only files inside the folder: a crafted metadata.yaml must not reach elsewhere.
        if p.components().any(|c| !matches!(c, Component::Normal(_))) {
            return Err(err(format!(
                "relative_file_paths entry {rel:?} is not a file inside the bag folder"
            )));
        }
        let full = dir.join(p);
        if full.is_file() {
            files.push(full);
        } else {
            warnings.push(format!(
                "{rel} is listed in metadata.yaml but missing: the log is read without it"
            ));
        }
    }
    if files.is_empty() {
        return Err(err("none of the files in relative_file_paths exists".into()));
    }
    Ok(Bag { files, warnings })
}

/// `rosbag2_bagfile_information.relative_file_paths` of a metadata.yaml.
pub fn relative_file_paths(text: &str) -> Result<Vec<String>, DecodeError> {
    use yaml_rust2::{Yaml, YamlLoader};
    let docs = YamlLoader::load_from_str(text)
        .map_err(|e| DecodeError::Invalid(format!("invalid YAML: {e}")))?;
    let info = docs
        .first()
        .map(|d| &d["rosbag2_bagfile_information"])
        .filter(|i| !i.is_badvalue())
        .ok_or(DecodeError::Invalid(
            "no rosbag2_bagfile_information: not a rosbag2 metadata.yaml".into(),
        ))?;
    let paths = match &info["relative_file_paths"] {
        Yaml::Array(a) => a,
        Yaml::BadValue => {
            return Err(DecodeError::Invalid(
                "rosbag2_bagfile_information has no relative_file_paths".into(),
            ));
        }
        other => {
            return Err(DecodeError::Invalid(format!(
                "relative_file_paths is not a list: {other:?}"
            )));
        }
    };
    if let Some(fmt) = info["compression_format"].as_str()
        && !fmt.is_empty()
        && info["compression_mode"].as_str() == Some("FILE")
    {
        return Err(DecodeError::Invalid(format!(
            "the bag's files are compressed whole ({fmt}, compression_mode FILE): decompress them first (ros2 bag decompress)"
        )));
    }
    paths
        .iter()
        .map(|p| {
            p.as_str().map(str::to_string).ok_or_else(|| {
                DecodeError::Invalid(format!("relative_file_paths entry {p:?} is not a string"))
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_lists_the_files_in_order() {
        let text = "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n  relative_file_paths:\n    - b_1.mcap\n    - b_0.mcap\n  compression_format: ''\n  compression_mode: ''\n";
        assert_eq!(relative_file_paths(text).unwrap(), ["b_1.mcap", "b_0.mcap"]);
        assert!(
            relative_file_paths("foo: 1\n")
                .unwrap_err()
                .to_string()
                .contains("rosbag2")
        );
        assert!(
            relative_file_paths("rosbag2_bagfile_information:\n  relative_file_paths: 3\n")
                .is_err()
        );
        assert!(relative_file_paths(": : :\n\t- [").is_err());
        let zipped = "rosbag2_bagfile_information:\n  relative_file_paths: [a_0.mcap.zstd]\n  compression_format: zstd\n  compression_mode: FILE\n";
        assert!(
            relative_file_paths(zipped)
                .unwrap_err()
                .to_string()
                .contains("decompress")
        );
    }

    #[test]
    fn folders_are_bags_by_metadata_or_by_their_split_names() {
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("run7");
        std::fs::create_dir(&bag).unwrap();
        for n in [10, 2, 0] {
            std::fs::write(bag.join(format!("run7_{n}.mcap")), b"").unwrap();
        }
        assert!(is_bag(&bag));
        let b = files(&bag).unwrap();
        let names: Vec<_> = b
            .files
            .iter()
            .map(|p| p.file_name().unwrap().to_str().unwrap())
            .collect();
        assert_eq!(names, ["run7_0.mcap", "run7_2.mcap", "run7_10.mcap"]);
        assert!(b.warnings[0].contains("no metadata.yaml"));
        // A file not named after the folder: a folder of separate logs.
        std::fs::write(bag.join("other.mcap"), b"").unwrap();
        assert!(!is_bag(&bag));
        // metadata.yaml makes it a bag; entries leaving the folder are refused.
        std::fs::write(
            bag.join("metadata.yaml"),
            "rosbag2_bagfile_information:\n  relative_file_paths: [run7_0.mcap, gone_1.mcap]\n",
        )
        .unwrap();
        let b = files(&bag).unwrap();
        assert_eq!(b.files, [bag.join("run7_0.mcap")]);
        assert!(
            b.warnings[0].contains("gone_1.mcap is listed"),
            "{:?}",
            b.warnings
        );
        std::fs::write(
            bag.join("metadata.yaml"),
            "rosbag2_bagfile_information:\n  relative_file_paths: [../../etc/passwd]\n",
        )
        .unwrap();
        let e = files(&bag).unwrap_err().to_string();
        assert!(
            e.contains("metadata.yaml") && e.contains("inside the bag folder"),
            "{e}"
        );
    }

    #[test]
    fn a_folder_of_bags_and_files_is_several_logs() {
        let dir = tempfile::tempdir().unwrap();
        let top = dir.path();
        for bag in ["b", "a"] {
            std::fs::create_dir(top.join(bag)).unwrap();
            std::fs::write(top.join(bag).join(format!("{bag}_0.mcap")), b"").unwrap();
        }
        std::fs::create_dir(top.join("empty")).unwrap();
        std::fs::write(top.join("c.mcap"), b"").unwrap();
        std::fs::write(top.join("notes.txt"), b"").unwrap();
        let logs = expand(&[top.to_path_buf()]).unwrap();
        assert_eq!(logs, [top.join("a"), top.join("b"), top.join("c.mcap")]);
        // A bag named directly is one log.
        assert_eq!(expand(&[top.join("a")]).unwrap(), [top.join("a")]);
        assert!(expand(&[top.join("empty")]).is_err());
    }
}
