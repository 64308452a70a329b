//! Long signals thinned to a few thousand points per trace, keeping every peak.

/// At most `max_points` `(sample, value)` pairs that keep the signal's shape: every sample when there are few,
/// else the minimum and maximum of each of `max_points / 2` equal buckets, in time order. Non-finite samples are
/// skipped; a stretch with no finite sample splits the trace into segments so no line is drawn across it.
pub(super) fn decimate(values: &[f32], max_points: usize) -> Vec<Vec<(usize, f32)>> {
    let mut segments = Vec::new();
    let mut current: Vec<(usize, f32)> = Vec::new();
    let mut gap = |current: &mut Vec<(usize, f32)>| {
        if !current.is_empty() {
            segments.push(std::mem::take(current));
        }
    };
    let n = values.len();
    if n <= max_points {
        for (i, &v) in values.iter().enumerate() {
            if v.is_finite() { current.push((i, v)) } else { gap(&mut current) }
        }
    } else {
        let buckets = (max_points / 2).max(1);
        for b in 0..buckets {
            let (start, end) = (b * n / buckets, (b + 1) * n / buckets);
            let mut low: Option<(usize, f32)> = None;
            let mut high: Option<(usize, f32)> = None;
            for (i, &v) in values[start..end].iter().enumerate().filter(|(_, v)| v.is_finite()) {
                if low.is_none_or(|(_, l)| v < l) {
                    low = Some((start + i, v));
                }
                if high.is_none_or(|(_, h)| v > h) {
                    high = Some((start + i, v));
                }
            }
            match (low, high) {
                (Some(l), Some(h)) if l.0 == h.0 => current.push(l),
                (Some(l), Some(h)) => current.extend(if l.0 < h.0 { [l, h] } else { [h, l] }),
                _ => gap(&mut current),
            }
        }
    }
    gap(&mut current);
    segments
}
