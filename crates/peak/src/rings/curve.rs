//! The smooth closed curves a ring's points are held to: a radius about the rays' centre as a
//! low-order Fourier series of the angle, fitted robustly to the detectors' candidates, and the
//! ellipse through the chosen points whose centre becomes the rays' centre.
//!
//! Least squares are solved by Givens rotations streamed into a small triangular factor (the
//! radius curve) or by the SVD (the conic): never the normal equations.

use nalgebra::{DMatrix, Matrix2, Vector2};

use super::{Pass, RingFit, RingOptions, find_ring, ring_uv};

/// A radius curve `r(a) = c0 + sum_k (c_2k-1 cos k a + c_2k sin k a)`, `a` in radians.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RadiusCurve {
    coefficients: Vec<f64>,
}

impl RadiusCurve {
    /// The radius at `angle` (radians).
    pub(crate) fn radius(&self, angle: f64) -> f64 {
        let mut basis = Harmonics::new(angle);
        let mut r = self.coefficients[0];
        for pair in self.coefficients[1..].chunks_exact(2) {
            let (c, s) = basis.next_pair();
            r += pair[0] * c + pair[1] * s;
        }
        r
    }
}

/// `cos k a`, `sin k a` for k = 1, 2, ... by the angle-addition recurrence.
struct Harmonics {
    step: (f64, f64),
    current: (f64, f64),
}

impl Harmonics {
    fn new(angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        Self {
            step: (c, s),
            current: (1.0, 0.0),
        }
    }

    fn next_pair(&mut self) -> (f64, f64) {
        let (c, s) = self.current;
        let (c1, s1) = self.step;
        self.current = (c * c1 - s * s1, s * c1 + c * s1);
        self.current
    }
}

/// Linear least squares `min |X b - y|` by Givens rotations applied row by row to an upper
/// triangular factor `R` and `Q^T y`: O(p^2) per row, no allocation after the first.
struct StreamedLeastSquares {
    params: usize,
    /// Row-major `params x params` upper triangle.
    r: Vec<f64>,
    qty: Vec<f64>,
    row: Vec<f64>,
}

impl StreamedLeastSquares {
    fn new(params: usize) -> Self {
        Self {
            params,
            r: vec![0.0; params * params],
            qty: vec![0.0; params],
            row: vec![0.0; params],
        }
    }

    /// Adds the observation `x . b = y`, `x` in `self.row`.
    fn add_row(&mut self, mut y: f64) {
        let p = self.params;
        for k in 0..p {
            let xk = self.row[k];
            if xk == 0.0 {
                continue;
            }
            let rkk = self.r[k * p + k];
            // No overflow to guard against at these magnitudes: `sqrt` is several times
            // cheaper than `hypot`.
            let norm = (rkk * rkk + xk * xk).sqrt();
            let (c, s) = (rkk / norm, xk / norm);
            self.r[k * p + k] = norm;
            for j in k + 1..p {
                let (rkj, xj) = (self.r[k * p + j], self.row[j]);
                self.r[k * p + j] = c * rkj + s * xj;
                self.row[j] = c * xj - s * rkj;
            }
            let qk = self.qty[k];
            self.qty[k] = c * qk + s * y;
            y = c * y - s * qk;
        }
    }

    /// The solution, or `None` when the factor is (numerically) rank deficient.
    fn solve(&self) -> Option<Vec<f64>> {
        let p = self.params;
        let largest = (0..p).map(|k| self.r[k * p + k].abs()).fold(0.0, f64::max);
        let mut b = vec![0.0; p];
        for k in (0..p).rev() {
            let rkk = self.r[k * p + k];
            if rkk.is_nan() || rkk.abs() <= 1e-9 * largest {
                return None;
            }
            let tail: f64 = (k + 1..p).map(|j| self.r[k * p + j] * b[j]).sum();
            b[k] = (self.qty[k] - tail) / rkk;
        }
        b.iter().all(|v| v.is_finite()).then_some(b)
    }
}

/// The least-squares radius curve of `order` harmonics through `(angle, radius)` points.
/// `None` when the points cannot determine it (too few, or all in too narrow a range).
pub(crate) fn fit_radius_curve(
    points: impl IntoIterator<Item = (f64, f64)>,
    order: usize,
) -> Option<RadiusCurve> {
    let mut solver = StreamedLeastSquares::new(2 * order + 1);
    let mut count = 0;
    for (angle, radius) in points {
        solver.row[0] = 1.0;
        let mut basis = Harmonics::new(angle);
        for k in 0..order {
            let (c, s) = basis.next_pair();
            solver.row[2 * k + 1] = c;
            solver.row[2 * k + 2] = s;
        }
        solver.add_row(radius);
        count += 1;
    }
    if count < 2 * order + 1 {
        return None;
    }
    solver
        .solve()
        .map(|coefficients| RadiusCurve { coefficients })
}

/// The ring of a pass and a second curve left out of it (a reflection, a second ring), if the
/// candidates beyond 4 gates of the first curve found agree on one on at least half as many
/// rays. Of the two, the ring is the brighter: the curve whose chosen peak has the larger
/// amplitude on most of the rays both are on (a reflection is a dimmer copy, however many rays
/// see it); on as many rays each, the larger summed amplitude over those rays, then the one on
/// more rays. Which curve this names first decides little when the two are close: each curve
/// can mix the ring and its reflection, and [`ring_near_its_ellipse`] refinds the ring from an
/// ellipse that does not depend on the naming.
pub(super) fn ring_and_second(
    pass: &Pass,
    options: &RingOptions,
) -> (Option<RingFit>, Option<RingFit>) {
    let Some(first) = find_ring(pass, options, &|_, _| true) else {
        return (None, None);
    };
    let Some(second) = second_beside(pass, options, &first) else {
        return (Some(first), None);
    };
    let (mut first_brighter, mut second_brighter) = (0usize, 0usize);
    let (mut first_sum, mut second_sum) = (0.0, 0.0);
    for (k, (a, b)) in first.chosen.iter().zip(&second.chosen).enumerate() {
        if let (Some(a), Some(b)) = (a, b) {
            let candidates = pass.candidates(k);
            let (a, b) = (candidates[*a].amplitude, candidates[*b].amplitude);
            first_sum += a;
            second_sum += b;
            if b > a {
                second_brighter += 1;
            } else if a > b {
                first_brighter += 1;
            }
        }
    }
    let second_is_ring = (second_brighter, second_sum, second.support)
        .partial_cmp(&(first_brighter, first_sum, first.support))
        .is_some_and(std::cmp::Ordering::is_gt);
    if second_is_ring {
        (Some(second), Some(first))
    } else {
        (Some(first), Some(second))
    }
}

/// A second curve beside `ring`: found among the candidates beyond 4 gates of its curve, on at
/// least half as many rays.
pub(super) fn second_beside(pass: &Pass, options: &RingOptions, ring: &RingFit) -> Option<RingFit> {
    // The ring's radius on each ray once: the search asks for every candidate many times.
    let ring_radius: Vec<f64> = pass
        .rays
        .iter()
        .map(|scan| ring.curve.radius(scan.angle))
        .collect();
    let left_out = |k: usize, i: usize| {
        (pass.candidates(k)[i].radius - ring_radius[k]).abs() > 4.0 * options.gate
    };
    find_ring(pass, options, &left_out).filter(|second| second.support * 2 >= ring.support)
}

/// The ellipse of a pass's ring, whose centre estimates the rays' centre. With a second curve
/// in view the two curves can each be a mix of the ring and its reflection (on rays where only
/// one of them shows, the curve takes it), and an ellipse through either is off. So the
/// ellipse is first fitted through the brighter of the two curves' points on each ray both are
/// on (the ring is the brighter wherever both show), then refitted through every point of
/// either curve within 4 gates of it, twice. The points go in ray order whichever curve holds
/// them, so the ellipse is the same to the bit whichever of the two is named the ring. Without a
/// second curve (or fewer than 6 rays that both are on): the ellipse through the ring's points.
pub(super) fn ring_ellipse(
    pass: &Pass,
    options: &RingOptions,
    ring: &RingFit,
    second: Option<&RingFit>,
) -> Option<Ellipse> {
    let uv = |k: usize, i: usize| {
        let p = pass.point(k, pass.candidates(k)[i]);
        (p.u, p.v)
    };
    let Some(second) = second else {
        return fit_ellipse(&ring_uv(pass, ring));
    };
    let pairs = || {
        ring.chosen
            .iter()
            .zip(&second.chosen)
            .enumerate()
            .map(|(k, (a, b))| (k, *a, *b))
    };
    let brighter: Vec<(f64, f64)> = pairs()
        .filter_map(|(k, a, b)| {
            let (a, b) = (a?, b?);
            let candidates = pass.candidates(k);
            // The brighter; on equal amplitudes the lower index, so that the naming is moot.
            let key = |i: usize| (candidates[i].amplitude, std::cmp::Reverse(i));
            let i = if key(a)
                .partial_cmp(&key(b))
                .is_some_and(std::cmp::Ordering::is_ge)
            {
                a
            } else {
                b
            };
            Some(uv(k, i))
        })
        .collect();
    let Some(mut ellipse) = fit_ellipse(&brighter) else {
        return fit_ellipse(&ring_uv(pass, ring));
    };
    // Per ray the candidates either curve chose, each once, by index.
    let either: Vec<(usize, (f64, f64))> = pairs()
        .flat_map(|(k, a, b)| {
            let (low, high) = match (a, b) {
                (Some(a), Some(b)) if a != b => (Some(a.min(b)), Some(a.max(b))),
                (Some(a), _) | (None, Some(a)) => (Some(a), None),
                (None, None) => (None, None),
            };
            [low, high].into_iter().flatten().map(move |i| (k, i))
        })
        .map(|(k, i)| (k, uv(k, i)))
        .collect();
    for _ in 0..2 {
        let near: Vec<(f64, f64)> = either
            .iter()
            .filter(|(k, (u, v))| {
                let radius = (u - pass.centre.0).hypot(v - pass.centre.1);
                ellipse
                    .line_crossings(pass.centre, pass.rays[*k].angle)
                    .is_some_and(|(_, far)| (far - radius).abs() <= 4.0 * options.gate)
            })
            .map(|(_, p)| *p)
            .collect();
        ellipse = fit_ellipse(&near).unwrap_or(ellipse);
    }
    Some(ellipse)
}

/// With a second curve in view and the centre inside the ring's ellipse ([`ring_ellipse`]),
/// the ring refound among the candidates within 4 gates of that ellipse: the curve found first
/// can be a mix of the ring and its reflection. Then once more within 4 gates of the ellipse
/// through the refound ring's own points: when the curve found first is no ring at all (the
/// wall's texture on a lit wall), the first ellipse mixes it in and strays from the ring by
/// more than 4 gates over whole sectors, whose rays would lose their points. `None` when it
/// does not apply or finds none.
pub(super) fn ring_near_its_ellipse(
    pass: &Pass,
    options: &RingOptions,
    ring: &RingFit,
    second: &RingFit,
) -> Option<RingFit> {
    let near_ellipse = |ellipse: &Ellipse| -> Option<RingFit> {
        if !ellipse.contains(pass.centre) {
            return None;
        }
        let crossings: Vec<Option<f64>> = pass
            .rays
            .iter()
            .map(|scan| {
                ellipse
                    .line_crossings(pass.centre, scan.angle)
                    .map(|(_, far)| far)
            })
            .collect();
        find_ring(pass, options, &|k, i| {
            crossings[k]
                .is_some_and(|r| (pass.candidates(k)[i].radius - r).abs() <= 4.0 * options.gate)
        })
    };
    let refound = near_ellipse(&ring_ellipse(pass, options, ring, Some(second))?)?;
    match fit_ellipse(&ring_uv(pass, &refound)).and_then(|ellipse| near_ellipse(&ellipse)) {
        Some(again) if again.support >= refound.support => Some(again),
        _ => Some(refound),
    }
}

/// An ellipse's centre and semi-axes, in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Ellipse {
    pub(crate) centre: (f64, f64),
    /// The larger and the smaller semi-axis.
    pub(crate) semi_axes: (f64, f64),
    /// The conic `[a, b, c, d, e, f]` on the coordinates `(x, y) = scale (u - u0, v - v0)`.
    conic: [f64; 6],
    origin: (f64, f64),
    scale: f64,
}

impl Ellipse {
    /// Whether `(u, v)` lies inside the ellipse (the conic has the sign it has at the centre).
    pub(crate) fn contains(&self, (u, v): (f64, f64)) -> bool {
        let value = |p: (f64, f64)| {
            let [a, b, c, d, e, f] = self.conic;
            let (x, y) = (
                (p.0 - self.origin.0) * self.scale,
                (p.1 - self.origin.1) * self.scale,
            );
            a * x * x + b * x * y + c * y * y + d * x + e * y + f
        };
        value((u, v)) * value(self.centre) > 0.0
    }

    /// The distances `t1 <= t2` at which the line `from + t (cos a, -sin a)` crosses the
    /// ellipse (`a` the ray's angle, radians), or `None` when it misses it.
    pub(crate) fn line_crossings(&self, from: (f64, f64), angle: f64) -> Option<(f64, f64)> {
        let [a, b, c, d, e, f] = self.conic;
        let (sin, cos) = angle.sin_cos();
        let (x0, y0) = (
            (from.0 - self.origin.0) * self.scale,
            (from.1 - self.origin.1) * self.scale,
        );
        let (dx, dy) = (cos * self.scale, -sin * self.scale);
        let qa = a * dx * dx + b * dx * dy + c * dy * dy;
        let qb = 2.0 * a * x0 * dx + b * (x0 * dy + y0 * dx) + 2.0 * c * y0 * dy + d * dx + e * dy;
        let qc = a * x0 * x0 + b * x0 * y0 + c * y0 * y0 + d * x0 + e * y0 + f;
        let discriminant = qb * qb - 4.0 * qa * qc;
        if discriminant.is_nan() || discriminant < 0.0 || qa == 0.0 {
            return None;
        }
        // The stable pair of roots: no cancellation between `qb` and the square root.
        let q = -0.5 * (qb + qb.signum() * discriminant.sqrt());
        let (t1, t2) = if q == 0.0 {
            (0.0, 0.0)
        } else {
            (q / qa, qc / q)
        };
        Some((t1.min(t2), t1.max(t2)))
    }
}

/// Passes of the ellipse fit; each drops the points far from the previous pass's conic.
const ELLIPSE_PASSES: usize = 4;
/// Points farther from the fitted conic than this many robust standard deviations (of the
/// first-order geometric distance) are left out of the next pass.
const ELLIPSE_REJECT_SIGMAS: f64 = 3.0;

/// The ellipse through `points` (u, v), fitted robustly: the algebraic conic of least
/// squares on Hartley-normalised coordinates (the smallest right singular vector of the design
/// matrix), refitted without the points whose Sampson distance is beyond 3 robust standard
/// deviations (at least 0.5 px). `None` when fewer than 6 points remain or the conic is not an
/// ellipse.
pub(crate) fn fit_ellipse(points: &[(f64, f64)]) -> Option<Ellipse> {
    let ((mu, mv), scale, normalised) = hartley(points, 6)?;
    let mut keep = vec![true; points.len()];
    let mut conic = None;
    for _ in 0..ELLIPSE_PASSES {
        let kept: Vec<&(f64, f64)> = normalised
            .iter()
            .zip(&keep)
            .filter_map(|(p, k)| k.then_some(p))
            .collect();
        if kept.len() < 6 {
            break;
        }
        let design = DMatrix::from_fn(kept.len(), 6, |i, j| {
            let (x, y) = *kept[i];
            [x * x, x * y, y * y, x, y, 1.0][j]
        });
        let c: [f64; 6] = smallest_right_singular_vector(design)?;
        let distances: Vec<f64> = normalised.iter().map(|&p| sampson(&c, p)).collect();
        let mut kept_distances: Vec<f64> = distances
            .iter()
            .zip(&keep)
            .filter_map(|(d, k)| k.then_some(*d))
            .collect();
        kept_distances.sort_by(f64::total_cmp);
        let median = kept_distances[kept_distances.len() / 2];
        let limit = (ELLIPSE_REJECT_SIGMAS * 1.4826 * median).max(0.5 * scale);
        conic = Some(c);
        let next: Vec<bool> = distances.iter().map(|&d| d <= limit).collect();
        if next == keep {
            break;
        }
        keep = next;
    }
    let [a, b, c, d, e, f] = conic?;
    // An ellipse has 4ac - b^2 > 0; its centre solves the gradient's zero.
    let discriminant = 4.0 * a * c - b * b;
    if discriminant.is_nan() || discriminant <= 0.0 {
        return None;
    }
    let m = Matrix2::new(2.0 * a, b, b, 2.0 * c);
    let centre = m.lu().solve(&Vector2::new(-d, -e))?;
    let (x0, y0) = (centre[0], centre[1]);
    let value_at_centre = a * x0 * x0 + b * x0 * y0 + c * y0 * y0 + d * x0 + e * y0 + f;
    // Semi-axes from the eigenvalues of the quadratic form, scaled by -value at the centre.
    let form = nalgebra::Matrix2::new(a, b / 2.0, b / 2.0, c);
    let eigen = form.symmetric_eigenvalues();
    let axes: Vec<f64> = eigen
        .iter()
        .map(|&l| (-value_at_centre / l).sqrt() / scale)
        .collect();
    if !axes.iter().all(|v| v.is_finite() && *v > 0.0) {
        return None;
    }
    Some(Ellipse {
        centre: (x0 / scale + mu, y0 / scale + mv),
        semi_axes: (axes[0].max(axes[1]), axes[0].min(axes[1])),
        conic: [a, b, c, d, e, f],
        origin: (mu, mv),
        scale,
    })
}

/// The mean of `points` (NaN for none).
pub(crate) fn mean_point(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    points
        .iter()
        .fold((0.0, 0.0), |(u, v), p| (u + p.0 / n, v + p.1 / n))
}

/// Points as [`hartley`] gives them: their mean, the scale, the moved points.
type Normalised = ((f64, f64), f64, Vec<(f64, f64)>);

/// `points` moved to their mean and scaled to a mean distance of `sqrt 2` from it (Hartley's
/// normalisation, which keeps the algebraic fits' design matrices well conditioned). `None` for
/// fewer than `fewest` points or points all in one place.
fn hartley(points: &[(f64, f64)], fewest: usize) -> Option<Normalised> {
    if points.len() < fewest.max(1) {
        return None;
    }
    let n = points.len() as f64;
    let (mu, mv) = mean_point(points);
    let spread = points
        .iter()
        .map(|p| ((p.0 - mu).powi(2) + (p.1 - mv).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    if spread.is_nan() || spread <= 0.0 {
        return None;
    }
    let scale = std::f64::consts::SQRT_2 / spread;
    let moved = points
        .iter()
        .map(|p| ((p.0 - mu) * scale, (p.1 - mv) * scale))
        .collect();
    Some(((mu, mv), scale, moved))
}

/// The right singular vector of `design` (`N` columns) of its smallest singular value: the unit
/// coefficients of least algebraic residual.
fn smallest_right_singular_vector<const N: usize>(design: DMatrix<f64>) -> Option<[f64; N]> {
    let svd = design.svd(false, true);
    let v_t = svd.v_t?;
    let smallest = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?
        .0;
    Some(std::array::from_fn(|j| v_t[(smallest, j)]))
}

/// The centre of the circle through `points` (u, v) of least algebraic residual: `A (x^2 +
/// y^2) + D x + E y + F = 0` on normalised coordinates, by the SVD. Unlike an ellipse, a circle
/// through an arc of a few tens of degrees is still well fixed. `None` for fewer than 3 points
/// or points on a line.
pub(crate) fn circle_centre(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let ((mu, mv), scale, normalised) = hartley(points, 3)?;
    let design = DMatrix::from_fn(normalised.len(), 4, |i, j| {
        let (x, y) = normalised[i];
        [x * x + y * y, x, y, 1.0][j]
    });
    let [a, d, e, _] = smallest_right_singular_vector::<4>(design)?;
    // A line through the points has A = 0: no centre.
    if a.is_nan() || a.abs() < 1e-9 {
        return None;
    }
    Some((-d / (2.0 * a) / scale + mu, -e / (2.0 * a) / scale + mv))
}

/// The first-order (Sampson) distance of `p` from the conic `c`.
fn sampson(c: &[f64; 6], (x, y): (f64, f64)) -> f64 {
    let value = c[0] * x * x + c[1] * x * y + c[2] * y * y + c[3] * x + c[4] * y + c[5];
    let gx = 2.0 * c[0] * x + c[1] * y + c[3];
    let gy = c[1] * x + 2.0 * c[2] * y + c[4];
    let g = gx.hypot(gy);
    if g > 0.0 {
        value.abs() / g
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Candidate, RayScan, SplitMix, plane::RaySpan, ring_points};
    use super::*;

    #[test]
    fn radius_curve_recovers_its_coefficients() {
        let truth = RadiusCurve {
            coefficients: vec![200.0, 3.0, -2.0, 10.0, 4.0],
        };
        let points: Vec<(f64, f64)> = (0..40)
            .map(|k| {
                let a = f64::from(k) * 0.157;
                (a, truth.radius(a))
            })
            .collect();
        let fitted = fit_radius_curve(points.iter().copied(), 2).unwrap();
        for (f, t) in fitted.coefficients.iter().zip(&truth.coefficients) {
            assert!((f - t).abs() < 1e-9, "{f} vs {t}");
        }
        // Too few points, or all at one angle: no curve.
        assert!(fit_radius_curve(points[..4].iter().copied(), 2).is_none());
        assert!(fit_radius_curve((0..10).map(|_| (0.5, 100.0)), 1).is_none());
    }

    /// A pass from `centre` whose rays hold the given candidates.
    fn pass_of(centre: (f64, f64), per_ray: &[Vec<Candidate>]) -> Pass {
        let count = per_ray.len();
        let mut candidates = Vec::new();
        let rays = per_ray
            .iter()
            .enumerate()
            .map(|(k, found)| {
                let start = candidates.len();
                candidates.extend_from_slice(found);
                RayScan {
                    angle: (360.0 * k as f64 / count as f64).to_radians(),
                    span: RaySpan {
                        first: 1.0,
                        exit: Some(1000.0),
                        clip_level: None,
                    },
                    candidates: start..candidates.len(),
                    samples: 0..0,
                    threshold: 0.0,
                    width_used: None,
                    error: None,
                }
            })
            .collect();
        Pass {
            centre,
            rays,
            candidates,
        }
    }

    #[test]
    fn the_ring_ellipse_beside_a_reflection_does_not_depend_on_which_curve_is_named_first() {
        // The ring: radius 200 about the rays' centre, amplitude 100, hidden on 0-90 degrees.
        // Its reflection: radius 170 about a point 12.6 px away, amplitude 50, hidden on 90-180.
        // Curve A takes the reflection where it shows alone and the ring elsewhere (a mix);
        // curve B is the reflection beyond it. An ellipse through either alone is off.
        let centre = (300.0, 300.0);
        let reflection_centre = (312.0, 296.0);
        let rays = 360;
        let reflection_at = |angle: f64| {
            // |centre + t d - reflection_centre| = 170, the positive root.
            let (sin, cos) = angle.sin_cos();
            let (dx, dy) = (
                centre.0 - reflection_centre.0,
                centre.1 - reflection_centre.1,
            );
            let b = dx * cos - dy * sin;
            let c = dx * dx + dy * dy - 170.0 * 170.0;
            -b + (b * b - c).sqrt()
        };
        let mut per_ray = Vec::new();
        let (mut a_chosen, mut b_chosen) = (Vec::new(), Vec::new());
        for k in 0..rays {
            let degrees = 360.0 * k as f64 / rays as f64;
            let angle = degrees.to_radians();
            let ring = Candidate {
                radius: 200.0,
                amplitude: 100.0,
                screened: None,
            };
            let reflection = Candidate {
                radius: reflection_at(angle),
                amplitude: 50.0,
                screened: None,
            };
            let (found, a, b) = if degrees < 90.0 {
                (vec![reflection], Some(0), None)
            } else if degrees < 180.0 {
                (vec![ring], Some(0), None)
            } else {
                (vec![reflection, ring], Some(1), Some(0))
            };
            per_ray.push(found);
            a_chosen.push(a);
            b_chosen.push(b);
        }
        let pass = pass_of(centre, &per_ray);
        let fit = |chosen: Vec<Option<usize>>| RingFit {
            curve: RadiusCurve {
                coefficients: vec![190.0],
            },
            support: chosen.iter().flatten().count(),
            chosen,
        };
        let (a, b) = (fit(a_chosen), fit(b_chosen));
        let options = RingOptions::default();
        let a_first = ring_ellipse(&pass, &options, &a, Some(&b)).unwrap();
        let b_first = ring_ellipse(&pass, &options, &b, Some(&a)).unwrap();
        assert_eq!(a_first, b_first);
        assert!(
            (a_first.centre.0 - centre.0).abs() < 1e-6
                && (a_first.centre.1 - centre.1).abs() < 1e-6,
            "{a_first:?}"
        );
        assert!(
            (a_first.semi_axes.0 - 200.0).abs() < 1e-6
                && (a_first.semi_axes.1 - 200.0).abs() < 1e-6
        );
        // The ring refound near that ellipse is the ring alone, on the 270 rays it shows on.
        let refound = ring_near_its_ellipse(&pass, &options, &b, &a).unwrap();
        assert_eq!(refound.support, 270);
        for (_, p) in ring_points(&pass, &refound) {
            assert!((p.radius - 200.0).abs() < 1e-9, "{p:?}");
        }
    }

    #[test]
    fn the_ring_and_its_reflection_are_found_among_many_weak_candidates() {
        // A coarse pass of 180 rays: the ring (radius 272, 100 above the threshold) hidden on
        // 250-290 degrees and where two cables cross (20-30, 130-140), its reflection (240,
        // 50 above) and a second one (294, 40 above) all round, and on every ray 10 maxima of
        // a lit wall's texture, 1-3 above. The search must name the ring and, beside it, the
        // reflection; drawing the candidates uniformly it settled on the reflection alone.
        let mut random = SplitMix(7);
        let candidate = |radius: f64, amplitude: f64| Candidate {
            radius,
            amplitude,
            screened: None,
        };
        let per_ray: Vec<Vec<Candidate>> = (0..180)
            .map(|k| {
                let degrees = 2.0 * f64::from(k);
                let hidden = [(20.0, 30.0), (130.0, 140.0), (250.0, 290.0)]
                    .iter()
                    .any(|(from, to)| (*from..*to).contains(&degrees));
                let mut found: Vec<Candidate> = (0..10)
                    .map(|_| candidate(30.0 + 500.0 * random.unit(), 1.0 + 2.0 * random.unit()))
                    .collect();
                found.extend([candidate(240.0, 50.0), candidate(294.0, 40.0)]);
                if !hidden {
                    found.push(candidate(272.0, 100.0));
                }
                found.sort_by(|a, b| a.radius.total_cmp(&b.radius));
                found
            })
            .collect();
        let pass = pass_of((480.0, 360.0), &per_ray);
        let (ring, second) = ring_and_second(&pass, &RingOptions::default());
        let (ring, second) = (ring.unwrap(), second.unwrap());
        let radii = |fit: &RingFit| -> Vec<f64> {
            fit.chosen
                .iter()
                .enumerate()
                .filter_map(|(k, c)| Some(pass.candidates(k)[(*c)?].radius))
                .collect()
        };
        // Every ray the ring shows on (150), and a texture maximum that happens to lie within
        // the gate on a hidden ray or two.
        assert!((150..=153).contains(&ring.support), "{}", ring.support);
        assert!(radii(&ring).iter().all(|&r| (r - 272.0).abs() <= 2.0));
        assert!(second.support >= 170, "{}", second.support);
        let on_a_reflection = |r: f64| (r - 240.0).abs() <= 2.0 || (r - 294.0).abs() <= 2.0;
        assert!(radii(&second).into_iter().all(on_a_reflection));
    }

    #[test]
    fn a_circle_through_a_short_arc_finds_its_centre() {
        // 40 degrees of a circle of radius 270 about (180, 150): the arc a coarse pass from
        // outside the ring sees.
        let arc: Vec<(f64, f64)> = (0..20)
            .map(|k| {
                let a = (300.0 + 2.0 * f64::from(k)).to_radians();
                (180.0 + 270.0 * a.cos(), 150.0 - 270.0 * a.sin())
            })
            .collect();
        let (u, v) = circle_centre(&arc).unwrap();
        assert!(
            (u - 180.0).abs() < 1e-6 && (v - 150.0).abs() < 1e-6,
            "{u} {v}"
        );
        // No centre for points on a line, or too few points.
        let line: Vec<(f64, f64)> = (0..10)
            .map(|k| (f64::from(k), 2.0 * f64::from(k)))
            .collect();
        assert_eq!(circle_centre(&line), None);
        assert_eq!(circle_centre(&arc[..2]), None);
    }

    #[test]
    fn ellipse_centre_and_axes_survive_outliers() {
        let (cx, cy, a, b, tilt) = (412.3, 287.9, 260.0, 190.0, 0.4f64);
        let mut points: Vec<(f64, f64)> = (0..200)
            .map(|k| {
                let t = f64::from(k) * std::f64::consts::TAU / 200.0;
                let (x, y) = (a * t.cos(), b * t.sin());
                (
                    cx + x * tilt.cos() - y * tilt.sin(),
                    cy + x * tilt.sin() + y * tilt.cos(),
                )
            })
            .collect();
        // A fifth of the points on a reflection 40 px inside.
        for p in points.iter_mut().step_by(5) {
            p.0 = cx + (p.0 - cx) * 0.85;
            p.1 = cy + (p.1 - cy) * 0.85;
        }
        let e = fit_ellipse(&points).unwrap();
        assert!(
            (e.centre.0 - cx).abs() < 1e-6 && (e.centre.1 - cy).abs() < 1e-6,
            "{e:?}"
        );
        assert!((e.semi_axes.0 - a).abs() < 1e-6 && (e.semi_axes.1 - b).abs() < 1e-6);
        // Along the major axis from 400 px beyond the centre: the crossings at 400 -+ a, the
        // start outside, the centre inside; a line well above the ellipse misses it.
        let from = (cx + 400.0 * tilt.cos(), cy + 400.0 * tilt.sin());
        let towards = std::f64::consts::PI - tilt; // -tilt in v-down image coordinates, reversed.
        let (t1, t2) = e.line_crossings(from, towards).unwrap();
        assert!(
            (t1 - 140.0).abs() < 1e-6 && (t2 - 660.0).abs() < 1e-6,
            "{t1} {t2}"
        );
        assert!(!e.contains(from) && e.contains((cx, cy)));
        assert!(e.line_crossings((cx, cy - 400.0), 0.0).is_none());
        // A straight line is no ellipse.
        let line: Vec<(f64, f64)> = (0..20)
            .map(|k| (f64::from(k), 2.0 * f64::from(k)))
            .collect();
        assert!(fit_ellipse(&line).is_none());
    }
}
