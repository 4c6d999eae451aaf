//! The `red-line` channel: a red laser line on a bright, white or coloured scene without a
//! laser-off frame.
//!
//! A colour difference such as `r-(g+b)/2` tells *where* a red laser is, but not exactly where
//! its centre is: where the laser clips the red on white paper, green and blue still rise (the
//! core turns white-ish) and the difference dips at the centre; a camera that stores colour at
//! half the horizontal resolution (4:2:2) smears the difference over pixel pairs and can shift
//! its peak pixels beside the intensity core. The intensity `r+g+b` has its peak at the core,
//! but white paper outshines a laser on dark ink there. So the channel takes each from where
//! it is right:
//!
//! 1. **Candidates from the colour.** The redness `r-(g+b)/2`, averaged over 3 pixels (at least
//!    one whole chroma pair), is compared with the row's own level (the median of the redness)
//!    and noise (from the MAD of its first differences, as [`crate::noise_threshold`], which a
//!    scene of black and white squares does not inflate). The gate is every run of pixels whose
//!    redness stands above the level by [`WEAK_SIGMAS`] noise SDs and [`WEAK_FRACTION`] of the
//!    row's strongest redness, that holds a pixel 5 noise SDs and [`STRONG_FRACTION`] of the
//!    strongest redness above it. The fractions are what keep a few-DN warm hump out when the
//!    row's median is offset (bluish paper); the noise keeps a row without the laser shut. The
//!    weak end lets a run hold the white-ish clipped core beside a redness hump, and stops it
//!    at neutral paper, so a narrow white gap beside a dim line on black ink stays outside.
//! 2. **Location from the intensity.** Inside the gate the profile is the white top-hat of
//!    `r+g+b` (the sum less its morphological opening over 2 x [`TOP_HAT_HALF_PX`] + 1
//!    pixels): the scene's own level, flat or sloped, is removed and the stripe's shape kept.
//!    Outside the gate the top-hat is scaled down by [`OUTSIDE_WEIGHT`] (so the row keeps a
//!    texture for the detectors' noise-based default threshold). In a run's weak ends (beyond
//!    its first and last pixel above the strong threshold) the top-hat is capped at
//!    [`TAIL_RATIO`] times the redness: where a dim line on black ink runs beside a narrow white
//!    gap, the gap's edge pixel takes a little of the line's colour (enough to stay in the
//!    run) and its top-hat, several times the line's, made it the row's peak. Between the
//!    strong pixels (a white-ish clipped core between two redness humps) the top-hat is kept.
//! 3. **Clipping.** No sample of the channel counts as clipped (its clip probe is 0): where
//!    the laser clips the red, green and blue still rise, so the sum keeps its peak at the
//!    core; censoring those samples by their red (as `gauss-fit` does with a clipped
//!    channel) lost more rows on real photographs than it gained.
//!
//! Every row is transformed on its own; a band (`--band`) averages the transformed rows. The
//! noise-based default threshold of the detectors then sees zeros with the stripe on them.
//! Limits: stripes wider than the top-hat (Gaussian sigma above about 2.5 px) lose their
//! flanks;
//! a scene whose own red stands out as much as the laser's (a red object) opens the gate there
//! too, and the brightest narrow feature inside the gates wins.

use crate::{NOISE_THRESHOLD_SIGMAS, noise_threshold};

/// A run of red pixels opens the gate when one of its pixels stands above the row's median
/// by 5 noise SDs and by this fraction of the row's strongest redness.
pub(crate) const STRONG_FRACTION: f64 = 0.5;
/// The run ends where the redness falls to this many noise SDs above the median ...
pub(crate) const WEAK_SIGMAS: f64 = 2.0;
/// ... or to this fraction of the row's strongest redness, whichever is higher.
pub(crate) const WEAK_FRACTION: f64 = 0.1;
/// Outside the gate the top-hat is scaled by this: far below any stripe inside, but the row
/// keeps a texture, so the detectors' default threshold measures a noise (a profile of exact
/// zeros and a few stripes would make its noise one of the stripes' steps).
pub(crate) const OUTSIDE_WEIGHT: f64 = 1.0 / 32.0;
/// In a run's weak ends (beyond its first and last strongly red pixel) the top-hat is at most
/// this many times the smoothed redness above the row's median. A red laser on neutral paper
/// or ink raises the sum `r+g+b` by about its redness (by `(1 + 2e) / (1 - e)` times it where
/// a share `e` of its light spills into green and blue: 2.5 at `e = 1/3`), so its flanks keep
/// their top-hat; the edge of a white gap beside the line, which takes only a little of the
/// line's colour, has a top-hat many times its redness. On the board photograph without its
/// laser-off frame, `gauss-fit` on this channel: 98.5 % of the line's rows found, 1.5 % of the
/// points off it without the cap; 99.6 % and 0.4 % with it (99.8 % and 0.2 % at a ratio of 2,
/// 99.2 % and 0.8 % at 4, back to 98.5 % and 1.5 % at 6).
pub(crate) const TAIL_RATIO: f64 = 2.5;
/// Half-width of the top-hat's structuring element (px).
pub(crate) const TOP_HAT_HALF_PX: usize = 6;

/// Fills `profile` and `probe` (each cleared first) with the `red-line` channel of one row of
/// `width` pixels, whose colour `colour(u, k)` is red (`k` 0), green (1) or blue (2).
pub(crate) fn red_line_row(
    width: usize,
    colour: impl Fn(usize, usize) -> f64,
    profile: &mut Vec<f64>,
    probe: &mut Vec<f64>,
) {
    let red: Vec<f64> = (0..width).map(|u| colour(u, 0)).collect();
    let intensity: Vec<f64> = (0..width)
        .map(|u| red[u] + colour(u, 1) + colour(u, 2))
        .collect();
    // r - (g+b)/2 = (3r - (r+g+b)) / 2.
    let redness: Vec<f64> = (0..width)
        .map(|u| 0.5 * (3.0 * red[u] - intensity[u]))
        .collect();
    let smoothed = box_mean(&redness, 1);
    let (gate, level) = red_runs(&redness, &smoothed);
    let background = opening(&intensity, TOP_HAT_HALF_PX);
    profile.clear();
    probe.clear();
    for u in 0..width {
        let top_hat = intensity[u] - background[u];
        let outside = OUTSIDE_WEIGHT * top_hat;
        profile.push(match gate[u] {
            Gate::Closed => outside,
            Gate::Core => top_hat,
            Gate::Tail => top_hat.min((TAIL_RATIO * (smoothed[u] - level)).max(outside)),
        });
        probe.push(0.0);
    }
}

/// Where a pixel lies with respect to the gate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Gate {
    /// Outside every run that opens the gate.
    Closed,
    /// Between the first and the last strongly red pixel of a run.
    Core,
    /// Beyond them, in the run's weak ends.
    Tail,
}

/// The gate: the runs of `smoothed` redness above the weak threshold that hold a pixel above
/// the strong one (see the module's docs), each split into its core and weak ends, and the
/// row's level (the median redness); the noise is that of the unsmoothed `redness`.
fn red_runs(redness: &[f64], smoothed: &[f64]) -> (Vec<Gate>, f64) {
    let level = median(&mut redness.to_vec());
    let sigma = ((noise_threshold(redness) - level) / NOISE_THRESHOLD_SIGMAS).max(0.0);
    let strongest = smoothed.iter().copied().fold(f64::NEG_INFINITY, f64::max) - level;
    let strong = level + (NOISE_THRESHOLD_SIGMAS * sigma).max(STRONG_FRACTION * strongest);
    let weak = level + (WEAK_SIGMAS * sigma).max(WEAK_FRACTION * strongest);
    let mut gate = vec![Gate::Closed; smoothed.len()];
    let mut start = 0;
    while start < smoothed.len() {
        if smoothed[start] <= weak {
            start += 1;
            continue;
        }
        let end = start
            + smoothed[start..]
                .iter()
                .position(|&x| x <= weak)
                .unwrap_or(smoothed.len() - start);
        let run = &smoothed[start..end];
        if let (Some(first), Some(last)) = (
            run.iter().position(|&x| x > strong),
            run.iter().rposition(|&x| x > strong),
        ) {
            gate[start..end].fill(Gate::Tail);
            gate[start + first..=start + last].fill(Gate::Core);
        }
        start = end;
    }
    (gate, level)
}

/// The median of `values` (reordered); 0 for none.
fn median(values: &mut [f64]) -> f64 {
    let n = values.len();
    if n == 0 {
        return 0.0;
    }
    values.sort_unstable_by(f64::total_cmp);
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// The mean of `values` over `u - half ..= u + half` (clipped to the row) at each `u`.
fn box_mean(values: &[f64], half: usize) -> Vec<f64> {
    (0..values.len())
        .map(|u| {
            let window = &values[u.saturating_sub(half)..(u + half + 1).min(values.len())];
            window.iter().sum::<f64>() / window.len() as f64
        })
        .collect()
}

/// The running extreme (`pick` of two) of `values` over `u - half ..= u + half` (clipped).
fn running(values: &[f64], half: usize, pick: fn(f64, f64) -> f64) -> Vec<f64> {
    (0..values.len())
        .map(|u| {
            values[u.saturating_sub(half)..(u + half + 1).min(values.len())]
                .iter()
                .copied()
                .reduce(pick)
                .unwrap_or(0.0)
        })
        .collect()
}

/// The morphological opening of `values` by a flat element of `2 half + 1` pixels: the
/// largest curve under `values` that such a window fits under everywhere (exact on a linear
/// background beside a narrower stripe).
fn opening(values: &[f64], half: usize) -> Vec<f64> {
    running(&running(values, half, f64::min), half, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sample of the profile's largest value.
    fn peak_of(profile: &[f64]) -> usize {
        (0..profile.len())
            .max_by(|&a, &c| profile[a].total_cmp(&profile[c]))
            .unwrap()
    }

    /// One row from red, green and blue rows.
    fn row(r: &[f64], g: &[f64], b: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (mut profile, mut probe) = (Vec::new(), Vec::new());
        red_line_row(r.len(), |u, k| [r, g, b][k][u], &mut profile, &mut probe);
        (profile, probe)
    }

    #[test]
    fn a_white_cored_red_stripe_on_sloped_white_paper_keeps_its_core() {
        // Paper: grey-white on a slope; the laser: red clipped at its core, green and blue
        // rising there (the core is white-ish), so r-(g+b)/2 dips at the centre.
        let n = 80;
        let centre = 40.0;
        let beam = |u: usize, s: f64| (-(u as f64 - centre).powi(2) / (2.0 * s * s)).exp();
        let paper = |u: usize| 150.0 + 0.3 * u as f64;
        let r: Vec<f64> = (0..n)
            .map(|u| (paper(u) + 300.0 * beam(u, 2.0)).min(255.0))
            .collect();
        let g: Vec<f64> = (0..n).map(|u| paper(u) + 90.0 * beam(u, 1.2)).collect();
        let b = g.clone();
        let (profile, probe) = row(&r, &g, &b);
        // The paper away from the line is gated out; the stripe is on (near) zero.
        assert!(
            profile[5].abs() < 1.0 && profile[75].abs() < 1.0,
            "{profile:?}"
        );
        let peak = peak_of(&profile);
        assert_eq!(peak, 40);
        // The paper's slope is gone: the stripe's centroid is the beam's centre.
        let mass: f64 = profile.iter().sum();
        let centroid = profile
            .iter()
            .enumerate()
            .map(|(u, v)| u as f64 * v)
            .sum::<f64>()
            / mass;
        assert!((centroid - centre).abs() < 0.2, "{centroid}: {profile:?}");
        // No sample counts as clipped, though the red is.
        assert_eq!(r[40], 255.0);
        assert!(probe.iter().all(|&p| p == 0.0));
    }

    #[test]
    fn the_edge_of_a_white_gap_beside_a_dim_line_on_black_ink_does_not_outrank_the_line() {
        // Row 304 of the board photograph (crates/peak/tests/data/real-stripes), u 258-300:
        // the line on black ink at u 274-277 (samples 16-19), a pixel at 279 (21) that is half
        // the white gap beside it and takes a little of the line's redness, then the gap.
        let r = [
            112.0, 22.0, 32.0, 32.0, 29.0, 29.0, 33.0, 43.0, 83.0, 166.0, 175.0, 175.0, 166.0,
            88.0, 20.0, 31.0, 84.0, 89.0, 103.0, 90.0, 54.0, 121.0, 171.0, 179.0, 171.0, 151.0,
            54.0, 20.0, 37.0, 58.0, 148.0, 181.0, 171.0, 169.0, 141.0, 35.0, 23.0, 22.0, 23.0,
            23.0, 26.0, 26.0, 27.0,
        ];
        let g = [
            119.0, 28.0, 33.0, 33.0, 30.0, 30.0, 23.0, 34.0, 79.0, 162.0, 182.0, 182.0, 173.0,
            95.0, 17.0, 27.0, 18.0, 22.0, 16.0, 3.0, 32.0, 100.0, 172.0, 180.0, 179.0, 159.0, 61.0,
            28.0, 36.0, 57.0, 152.0, 184.0, 183.0, 180.0, 144.0, 38.0, 24.0, 23.0, 24.0, 24.0,
            25.0, 25.0, 26.0,
        ];
        let b = [
            135.0, 44.0, 44.0, 44.0, 38.0, 38.0, 40.0, 51.0, 90.0, 172.0, 194.0, 194.0, 184.0,
            106.0, 25.0, 35.0, 36.0, 40.0, 36.0, 23.0, 40.0, 107.0, 176.0, 184.0, 185.0, 165.0,
            73.0, 39.0, 43.0, 64.0, 157.0, 190.0, 195.0, 192.0, 152.0, 46.0, 28.0, 27.0, 28.0,
            28.0, 30.0, 30.0, 31.0,
        ];
        let (profile, _) = row(&r, &g, &b);
        let peak = peak_of(&profile);
        // The gap's edge is in the gate's weak end, and its top-hat (some 270 DN against the
        // line's 70) is cut to a few times its redness: it was the row's peak.
        assert!((16..=19).contains(&peak), "peak at {peak}: {profile:?}");
        assert!(profile[21] < profile[17].min(profile[18]), "{profile:?}");
    }

    #[test]
    fn a_faint_warm_hump_on_a_bluish_row_does_not_open_the_gate() {
        // Bluish paper (redness about -10) with a warm 6-DN hump at the edge and the laser.
        let n = 100;
        let mut r = vec![180.0; n];
        let g = vec![185.0; n];
        let b = vec![195.0; n];
        for v in &mut r[0..8] {
            *v += 16.0;
        }
        for (u, v) in r.iter_mut().enumerate() {
            *v += 60.0 * (-((u as f64 - 60.0).powi(2)) / 4.0).exp();
        }
        let (profile, _) = row(&r, &g, &b);
        assert!(profile[..12].iter().all(|&v| v == 0.0), "{profile:?}");
        assert!(profile[60] > 50.0);
    }

    #[test]
    fn a_row_of_neutral_noise_has_no_gate() {
        // Deterministic pseudo-noise of a few DN on grey.
        let n = 200;
        let noise = |u: usize, k: usize| ((u * 7919 + k * 104_729) % 11) as f64 - 5.0;
        let r: Vec<f64> = (0..n).map(|u| 120.0 + noise(u, 0)).collect();
        let g: Vec<f64> = (0..n).map(|u| 120.0 + noise(u, 1)).collect();
        let b: Vec<f64> = (0..n).map(|u| 120.0 + noise(u, 2)).collect();
        let (profile, _) = row(&r, &g, &b);
        // The top-hat of the noise reaches tens of DN; scaled down outside the gate, below 1.
        let open = profile.iter().filter(|&&v| v >= 1.0).count();
        assert!(open < n / 10, "{open} of {n} samples open");
    }
}
