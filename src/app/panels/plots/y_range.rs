//! The y range of a following plot: the visible data without their rare spikes, never
//! narrower than the plot's smallest span, and steady from frame to frame.
//!
//! A plain min/max range is held hostage by one sample (a noise spike of the acceleration
//! estimate, a kick of a step) and, once the transient has scrolled out, stretches the
//! steady-state noise over the whole height. Here: the 0.2 % and 99.8 % quantiles of the
//! visible points (references always wholly inside), padded by 8 %, at least `min_span`
//! wide; the range grows at once but shrinks only once the data need less than 60 % of it,
//! so it does not breathe with the noise.
//!
//! Must not: draw, or change a range the user has zoomed or dragged (the panel applies
//! this only while following).

/// Fraction of the points each side that may fall outside the range (spikes).
const TAIL: f64 = 0.002;
/// Padding each side, as a fraction of the data's span.
const PAD: f64 = 0.08;
/// The range shrinks only when the data need less than this fraction of it.
const SHRINK_BELOW: f64 = 0.6;

/// The range `[lo, hi]` for `values` (any order, non-finite ones skipped), always containing
/// `must` (e.g. the reference's extremes), at least `min_span` wide. None without data.
pub fn robust_range(
    values: &mut Vec<f64>,
    must: Option<(f64, f64)>,
    min_span: f64,
) -> Option<(f64, f64)> {
    values.retain(|v| v.is_finite());
    let (mut lo, mut hi) = if values.is_empty() {
        must?
    } else {
        let n = values.len();
        let k = ((n as f64 * TAIL).floor() as usize).min((n - 1) / 2);
        let (_, lo, _) = values.select_nth_unstable_by(k, f64::total_cmp);
        let lo = *lo;
        let (_, hi, _) = values.select_nth_unstable_by(n - 1 - k, f64::total_cmp);
        (lo, *hi)
    };
    if let Some((a, b)) = must.filter(|(a, b)| a.is_finite() && b.is_finite()) {
        lo = lo.min(a);
        hi = hi.max(b);
    }
    let pad = (hi - lo) * PAD;
    let (mut lo, mut hi) = (lo - pad, hi + pad);
    let span = hi - lo;
    if span < min_span {
        let mid = 0.5 * (lo + hi);
        lo = mid - 0.5 * min_span;
        hi = mid + 0.5 * min_span;
    }
    Some((lo, hi))
}

/// Keep `previous` while `next` fits inside it and needs at least [`SHRINK_BELOW`] of it;
/// else take `next`.
pub fn steady(previous: Option<(f64, f64)>, next: (f64, f64)) -> (f64, f64) {
    match previous {
        Some((plo, phi))
            if next.0 >= plo
                && next.1 <= phi
                && (next.1 - next.0) >= SHRINK_BELOW * (phi - plo) =>
        {
            (plo, phi)
        }
        _ => next,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_spike_does_not_set_the_range() {
        let mut v: Vec<f64> = (0..2000).map(|i| (f64::from(i) * 0.01).sin()).collect();
        v[700] = 500.0;
        let (lo, hi) = robust_range(&mut v, None, 0.1).unwrap();
        assert!(hi < 1.5 && lo > -1.5, "{lo}..{hi}");
        assert!(
            hi > 1.0 && lo < -1.0,
            "the sine itself is inside: {lo}..{hi}"
        );
    }

    #[test]
    fn steady_noise_is_not_stretched_over_the_plot() {
        let mut v: Vec<f64> = (0..1000)
            .map(|i| 20.0 + 0.01 * (f64::from(i % 7) - 3.0))
            .collect();
        let (lo, hi) = robust_range(&mut v, None, 4.0).unwrap();
        assert!((hi - lo - 4.0).abs() < 1e-9 && (lo + hi) / 2.0 > 19.9);
    }

    #[test]
    fn the_reference_is_always_inside() {
        let mut v = vec![0.0; 100];
        let (lo, hi) = robust_range(&mut v, Some((-5.0, 30.0)), 1.0).unwrap();
        assert!(lo <= -5.0 && hi >= 30.0);
        assert_eq!(robust_range(&mut Vec::new(), None, 1.0), None);
        assert_eq!(robust_range(&mut vec![f64::NAN], None, 1.0), None);
    }

    #[test]
    fn the_range_grows_at_once_and_shrinks_only_when_much_too_wide() {
        let r = steady(None, (0.0, 10.0));
        assert_eq!(r, (0.0, 10.0));
        // Slightly smaller data: kept.
        assert_eq!(steady(Some(r), (1.0, 9.0)), (0.0, 10.0));
        // Much smaller: shrinks.
        assert_eq!(steady(Some(r), (2.0, 4.0)), (2.0, 4.0));
        // Leaves it: the new range.
        assert_eq!(steady(Some(r), (5.0, 20.0)), (5.0, 20.0));
    }
}
