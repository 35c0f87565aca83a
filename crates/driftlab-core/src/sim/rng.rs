//! Seeded random streams: the only way the simulators get randomness.
//!
//! A simulation is reproducible bit for bit from a `(seed, stream)` pair, and independent of
//! how work is spread over threads, because every independent unit of work (an axis, a
//! process within an axis' model) draws from its own ChaCha8 keystream, chosen by identifiers
//! rather than by the order in which threads happen to run.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// log₂ of the keystream length, in 32-bit words, reserved for one part of a stream.
const PART_WORDS_LOG2: u32 = 60;

/// How many parts one stream splits into: ChaCha8 positions are 68-bit word offsets, and each
/// part owns 2^60 words (4 EiB), far more than any simulation draws.
pub const PARTS_PER_STREAM: u64 = 1 << (68 - PART_WORDS_LOG2);

/// The random number generator for stream `stream` of `seed`. Distinct streams of one seed
/// are independent keystreams (ChaCha8 nonces), so each (seed, stream) pair is its own
/// reproducible source.
pub fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Part `part` of stream `stream_id` of `seed`: the same keystream as [`stream`], started at
/// word `part · 2^60`, so the parts never overlap. Part 0 is the stream itself.
///
/// # Panics
/// If `part >= PARTS_PER_STREAM`.
pub fn part(seed: u64, stream_id: u64, part: u64) -> ChaCha8Rng {
    assert!(
        part < PARTS_PER_STREAM,
        "stream part {part} out of range (at most {PARTS_PER_STREAM} parts)"
    );
    let mut rng = stream(seed, stream_id);
    rng.set_word_pos(u128::from(part) << PART_WORDS_LOG2);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngCore;

    fn first_words(mut rng: ChaCha8Rng) -> Vec<u64> {
        (0..8).map(|_| rng.next_u64()).collect()
    }

    #[test]
    fn streams_are_reproducible_and_distinct() {
        assert_eq!(first_words(stream(1, 2)), first_words(stream(1, 2)));
        assert_ne!(first_words(stream(1, 2)), first_words(stream(1, 3)));
        assert_ne!(first_words(stream(1, 2)), first_words(stream(2, 2)));
    }

    #[test]
    fn parts_start_at_disjoint_positions() {
        assert_eq!(first_words(part(5, 9, 0)), first_words(stream(5, 9)));
        assert_ne!(first_words(part(5, 9, 0)), first_words(part(5, 9, 1)));
        let last = part(5, 9, PARTS_PER_STREAM - 1);
        assert_eq!(last.get_word_pos(), u128::from(PARTS_PER_STREAM - 1) << 60);
        assert_eq!(last.get_stream(), 9);
    }

    #[test]
    #[should_panic(expected = "out of range")]
    fn part_index_is_bounded() {
        part(0, 0, PARTS_PER_STREAM);
    }
}
