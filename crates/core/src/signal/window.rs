//! Windowing: the one place that decides where the analysis windows of a sample stream fall.
//!
//! Every feature, model and report cuts windows through [`windows`], so training, replay and live
//! decoding always agree on which samples a window holds.

use std::ops::Range;

use crate::vocab::CHANNELS;

/// The sample ranges of the full windows of `length` samples over a stream of `n_samples`, the
/// first starting at sample 0 and each next one `increment` samples later.
///
/// This is LibEMG's `utils.get_windows` convention: `⌊(n − length) / increment⌋ + 1` windows, and
/// a trailing stretch too short for another full window is dropped (500 samples with 200/25 give 13
/// windows, 498 give 12). Unlike LibEMG, a stream shorter than one window gives no window at all
/// rather than one short window.
///
/// # Panics
///
/// If `length` or `increment` is zero (no window, or the same window for ever).
pub fn windows(n_samples: usize, length: usize, increment: usize) -> impl ExactSizeIterator<Item = Range<usize>> {
    assert!(length > 0, "a window must hold at least one sample");
    assert!(increment > 0, "windows must advance by at least one sample");
    let count = match n_samples.checked_sub(length) {
        Some(spare) => spare / increment + 1,
        None => 0,
    };
    (0..count).map(move |i| {
        let start = i * increment;
        start..start + length
    })
}

/// The full windows of a multi-channel stream, cut as [`windows`] cuts them.
///
/// # Panics
///
/// As [`windows`].
pub fn windowed(
    x: &[[f32; CHANNELS]],
    length: usize,
    increment: usize,
) -> impl ExactSizeIterator<Item = &[[f32; CHANNELS]]> {
    windows(x.len(), length, increment).map(move |range| &x[range])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_full_windows_as_libemg_does() {
        assert_eq!(windows(500, 200, 25).len(), 13, "LibEMG's test file: 13 rows of MATLAB values");
        assert_eq!(windows(498, 200, 25).len(), 12, "a trailing partial window is dropped");
        assert_eq!(windows(200, 200, 25).len(), 1);
        assert_eq!(windows(224, 200, 25).len(), 1);
        assert_eq!(windows(225, 200, 25).len(), 2);
    }

    #[test]
    fn a_stream_shorter_than_a_window_has_none() {
        assert_eq!(windows(199, 200, 25).len(), 0);
        assert_eq!(windows(0, 1, 1).len(), 0);
    }

    #[test]
    fn windows_start_every_increment_and_span_their_length() {
        let got: Vec<_> = windows(10, 4, 3).collect();
        assert_eq!(got, [0..4, 3..7, 6..10]);
        let touching: Vec<_> = windows(6, 2, 2).collect();
        assert_eq!(touching, [0..2, 2..4, 4..6], "increment = length: back to back, no overlap");
        let gapped: Vec<_> = windows(7, 2, 3).collect();
        assert_eq!(gapped, [0..2, 3..5], "increment > length skips samples");
    }

    #[test]
    #[should_panic(expected = "advance")]
    fn a_zero_increment_is_refused() {
        let _ = windows(10, 4, 0);
    }

    #[test]
    #[should_panic(expected = "at least one sample")]
    fn a_zero_length_is_refused() {
        let _ = windows(10, 0, 1);
    }

    #[test]
    fn windowed_hands_out_the_samples_of_each_range() {
        let x: Vec<[f32; CHANNELS]> = (0..7).map(|i| [i as f32; CHANNELS]).collect();
        let firsts: Vec<f32> = windowed(&x, 3, 2).map(|w| w[0][0]).collect();
        assert_eq!(firsts, [0.0, 2.0, 4.0]);
        assert!(windowed(&x, 3, 2).all(|w| w.len() == 3));
        assert_eq!(windowed(&x, 3, 2).last().unwrap(), &x[4..7]);
    }
}
