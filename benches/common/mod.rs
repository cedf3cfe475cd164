//! What the benchmarks share: whether this run measures (`cargo bench`) or only checks that each
//! bench still runs (`cargo test --benches`, criterion's test mode, which the test command runs),
//! and how much of a bench's own measurement to do either way.

/// `cargo bench` measures; `cargo test --benches` (and `cargo bench -- --test`) runs every bench
/// once, as criterion's test mode does, so a bench that rots fails the test command.
pub fn measuring() -> bool {
    let args: Vec<String> = std::env::args().collect();
    args.iter().any(|a| a == "--bench") && !args.iter().any(|a| a == "--test")
}

/// `full` when measuring, else `quick`: the size of a bench's own first pass or its inputs.
#[allow(dead_code)]
pub fn size<T>(full: T, quick: T) -> T {
    if measuring() { full } else { quick }
}
