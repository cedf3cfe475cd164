//! Writes the container fuzz target's seeds (`fuzz/seeds/container/`): small synthetic trial logs
//! with zstd, lz4 and uncompressed chunks, with and without a summary.
use graspcaps::log::rig::{synthetic, writer::WriterOptions};

fn main() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/seeds/container");
    std::fs::create_dir_all(&dir).unwrap();
    for (name, compression, summary) in [
        ("zstd.mcap", Some(mcap::Compression::Zstd), true),
        ("lz4.mcap", Some(mcap::Compression::Lz4), true),
        ("plain.mcap", None, true),
        ("no_summary.mcap", Some(mcap::Compression::Zstd), false),
    ] {
        let spec = synthetic::Spec::small(WriterOptions {
            compression,
            chunk_size: 4096,
            summary,
        });
        let bytes = synthetic::to_vec(&spec);
        println!("{name}: {} bytes", bytes.len());
        std::fs::write(dir.join(name), bytes).unwrap();
    }
}
