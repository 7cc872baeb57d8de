//! Helpers shared by the unit tests (compiled only for tests).

/// A xorshift stream of numbers in [0, 1): the brute-force tests' random lines and points, the
/// same for every run.
pub(crate) fn uniform_stream(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}
