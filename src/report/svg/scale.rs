//! Scales from data to pixels, and ticks on a 1-2-5 step.

use super::*;

/// Linear map from a data interval onto a pixel interval; the data interval is never empty.
#[derive(Debug, Clone, Copy)]
pub(super) struct Scale {
    pub(super) d0: f64,
    pub(super) d1: f64,
    pub(super) r0: f64,
    pub(super) r1: f64,
}

impl Scale {
    pub(super) fn new(d0: f64, d1: f64, r0: f64, r1: f64) -> Scale {
        let (d0, d1) = widen(d0, d1);
        Scale { d0, d1, r0, r1 }
    }

    pub(super) fn map(&self, v: f64) -> f64 {
        self.r0 + (v - self.d0) / (self.d1 - self.d0) * (self.r1 - self.r0)
    }
}

/// An axis interval and the step of its ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Ticks {
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) step: f64,
}

impl Ticks {
    pub(super) const UNIT: Ticks = Ticks { lo: 0.0, hi: 1.0, step: 0.2 };

    /// The data interval stretched outwards to whole steps.
    pub(super) fn nice(lo: f64, hi: f64, target: f64, whole: bool) -> Ticks {
        let (lo, hi) = widen(lo, hi);
        let mut step = nice_step(hi - lo, target);
        if whole && step < 1.0 {
            step = 1.0;
        }
        Ticks { lo: (lo / step).floor() * step, hi: (hi / step).ceil() * step, step }
    }

    /// The interval as given, with ticks at the whole steps inside it.
    pub(super) fn fixed(lo: f64, hi: f64, target: f64) -> Ticks {
        let (lo, hi) = widen(lo, hi);
        Ticks { lo, hi, step: nice_step(hi - lo, target) }
    }

    pub(super) fn values(&self) -> Vec<f64> {
        let first = (self.lo / self.step - 1e-9).ceil();
        let last = (self.hi / self.step + 1e-9).floor();
        let mut values = Vec::new();
        let mut k = first;
        while k <= last && values.len() < 100 {
            values.push(k * self.step);
            k += 1.0;
        }
        values
    }

    pub(super) fn labels(&self) -> Vec<String> {
        self.values().into_iter().map(|v| tick_label(v, self.step)).collect()
    }
}

/// A tick step of 1, 2 or 5 times a power of ten giving about `target` intervals over `span`.
pub(super) fn nice_step(span: f64, target: f64) -> f64 {
    let raw = span / target.max(1.0);
    let magnitude = 10f64.powf(raw.log10().floor());
    let mantissa = raw / magnitude;
    let nice = if mantissa <= 1.0 {
        1.0
    } else if mantissa <= 2.0 {
        2.0
    } else if mantissa <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * magnitude
}

/// An interval that is never empty or too narrow to step through: a constant value gets room around it.
pub(super) fn widen(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let magnitude = lo.abs().max(hi.abs());
    if hi - lo > magnitude * 1e-9 {
        return (lo, hi);
    }
    let pad = if magnitude > 0.0 { magnitude * 0.1 } else { 1.0 };
    let mid = (lo + hi) / 2.0;
    (mid - pad, mid + pad)
}

pub(super) fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

pub(super) fn valid_range(range: Option<(f64, f64)>) -> Option<(f64, f64)> {
    range.filter(|&(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi)
}

pub(super) fn finite2(x: f64, y: f64) -> bool {
    x.is_finite() && y.is_finite()
}
