//! Every hash of the program, in one place: SHA-256 for file identity, and the SplitMix64
//! mixer from which every seeded stream derives (samples, the procedural body, the detector's
//! noise), so a stream is a pure function of its inputs, never of a crate version, a thread or
//! a call order.

use sha2::{Digest, Sha256};

/// SHA-256 of `bytes`, as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Mixes 64 bits to 64 bits (SplitMix64's finaliser): a good cheap hash for seeding.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Hash of several words, order-sensitive.
#[inline]
pub fn hash_words(words: &[u64]) -> u64 {
    words.iter().fold(0x51_7cc1_b727_220a_u64, |h, &w| mix64(h ^ mix64(w)))
}
