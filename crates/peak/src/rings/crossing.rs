//! Rays from a centre outside the ring. Such a ray crosses the ring twice or not at all, and
//! the radius curve `r(angle)` about the centre holds one crossing per ray (on some rays the
//! nearer, on others the farther). When the centre lies outside the ellipse through the ring's
//! points (those of the ring and of a second curve, which on such rays is most often the far
//! side of the same ring), each ray is crossed with that ellipse instead: its point is the
//! candidate within the gate of the first crossing inside the image (the nearer one, or the
//! farther when the nearer lies outside the image), `ok`, and the message names the other
//! crossing's u, v and radius; a ray that misses the ellipse is `no_peak`, one whose
//! candidates all lie off that crossing `off_ring`. A centre inside the ellipse (every
//! estimated centre) keeps the curve's choice.

use super::curve::{Ellipse, fit_ellipse};
use super::{Pass, RayRecord, RayStatus, RingFit, RingOptions, nearest, ring_points, ring_uv};

/// Each ray's outcome under the ellipse's crossings.
pub(super) struct NearerCrossings {
    /// Per ray: the status, the candidate kept and the message; `None` for rays left as the
    /// records have them (an error, a ray outside the image).
    outcomes: Vec<Option<(RayStatus, Option<usize>, String)>>,
    /// The second curve lies on the ellipse (the ring's far side): no second ring to name.
    pub(super) second_is_far_side: bool,
}

/// The crossings rule when the pass's centre lies outside the ellipse through the ring's
/// points; `None` otherwise (no ring, no ellipse, the centre inside).
pub(super) fn nearer_crossings(
    pass: &Pass,
    ring: Option<&RingFit>,
    second: Option<&RingFit>,
    options: &RingOptions,
) -> Option<NearerCrossings> {
    let ring = ring?;
    // The ring's points alone can lie on too short an arc for an ellipse; with the second
    // curve's (the far side) they go round the ring.
    let mut points = ring_uv(pass, ring);
    if fit_ellipse(&points).is_some_and(|e| e.contains(pass.centre)) {
        return None;
    }
    points.extend(second.map(|s| ring_uv(pass, s)).unwrap_or_default());
    let ellipse = fit_ellipse(&points)?;
    if ellipse.contains(pass.centre) {
        return None;
    }
    let outcomes = (0..pass.rays.len())
        .map(|k| outcome(pass, k, &ellipse, options))
        .collect();
    let second_is_far_side = second.is_some_and(|second| {
        let on_ellipse = ring_points(pass, second)
            .filter(|(k, p)| {
                ellipse
                    .line_crossings(pass.centre, pass.rays[*k].angle)
                    .is_some_and(|(t1, t2)| {
                        (p.radius - t1).abs().min((p.radius - t2).abs()) <= 4.0 * options.gate
                    })
            })
            .count();
        on_ellipse * 2 >= second.support
    });
    Some(NearerCrossings {
        outcomes,
        second_is_far_side,
    })
}

/// The outcome of ray `k` against the ellipse's crossings.
fn outcome(
    pass: &Pass,
    k: usize,
    ellipse: &Ellipse,
    options: &RingOptions,
) -> Option<(RayStatus, Option<usize>, String)> {
    let scan = &pass.rays[k];
    let exit = scan.span.exit?;
    if scan.error.is_some() {
        return None;
    }
    let Some((near, far)) = ellipse
        .line_crossings(pass.centre, scan.angle)
        .filter(|(_, far)| *far > 0.0)
    else {
        return Some((
            RayStatus::NoPeak,
            None,
            "the ray misses the ring (the ellipse through its points; the centre lies \
             outside it)"
                .to_string(),
        ));
    };
    let inside = |t: f64| t >= scan.span.first - options.gate && t <= exit + options.gate;
    let (kept, other) = if near > 0.0 && inside(near) {
        (near, far)
    } else {
        (far, near)
    };
    let other_uv = pass.point(
        k,
        super::Candidate {
            radius: other,
            amplitude: 0.0,
            screened: None,
        },
    );
    let other_note = format!(
        "the ray crosses the ring twice: the other crossing at {:.1},{:.1} ({other:.1} px{})",
        other_uv.u,
        other_uv.v,
        if other > 0.0 && inside(other) {
            ""
        } else {
            ", outside the image"
        }
    );
    if !inside(kept) {
        return Some((
            RayStatus::NoPeak,
            None,
            format!(
                "the ring lies outside the image on this ray (crossings at {near:.1} and \
                 {far:.1} px, the ray inside the image from {:.1} to {exit:.1} px)",
                scan.span.first
            ),
        ));
    }
    let candidates = pass.candidates(k);
    Some(match nearest(candidates, kept) {
        Some((i, d)) if d <= options.gate => (RayStatus::Ok, Some(i), other_note),
        Some((_, d)) => (
            RayStatus::OffRing,
            None,
            format!(
                "{} peak(s), the nearest {d:.1} px off the ring's crossing at {kept:.1} px \
                 (gate {} px); {other_note}",
                candidates.len(),
                options.gate
            ),
        ),
        None => (
            RayStatus::NoPeak,
            None,
            format!("no peak on the ray; {other_note}"),
        ),
    })
}

impl NearerCrossings {
    /// The candidates the rule keeps: `(ray, candidate within the ray's)`.
    pub(super) fn chosen(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.outcomes
            .iter()
            .enumerate()
            .filter_map(|(k, outcome)| Some((k, outcome.as_ref()?.1?)))
    }

    /// Rewrites the records of the rays the rule decides.
    pub(super) fn apply(&self, pass: &Pass, records: &mut [RayRecord]) {
        for (k, (record, outcome)) in records.iter_mut().zip(&self.outcomes).enumerate() {
            if let Some((status, chosen, message)) = outcome {
                record.status = *status;
                record.point = chosen.map(|i| pass.point(k, pass.candidates(k)[i]));
                record.message.clone_from(message);
            }
        }
    }
}
