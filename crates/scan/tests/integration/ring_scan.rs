//! Ring scans on simulated frames: a plane ring head and a cone ring head driven straight down
//! an oval pipe off its axis and yawed 3 deg, their ring pixels projected from the wall with
//! noise and an occluded sector; the frames' ovality (through the pose from the rings' offsets)
//! is that of the pipe's cross-section, the written point clouds, radius map and report hold
//! the points of the wall, and encoder counts give what the equivalent distances give.

// Test helpers outside #[test] functions may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::Path;

use laserprof_camera::ring_records::parse_ring_records;
use laserprof_camera::{LaserSurface, LensModel, PinholeCamera, RingHead};
use laserprof_pipe::SectionGeometry;
use laserprof_pipe::SectionPoint;
use laserprof_pipe::output::ply::read_ascii_cloud;
use laserprof_scan::ring_scan::{RingScanOptions, parse_frames, process_ring_scan};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const HEADER: &str = "path,ray,angle_deg,status,u,v,radius_px,amplitude,width_used,message\n";
/// The pipe's semi-axes, mm: horizontal, vertical.
const A: f64 = 104.0;
const B: f64 = 99.0;
const YAW: f64 = 0.05236; // 3 deg

fn camera() -> PinholeCamera {
    PinholeCamera::new(
        960,
        720,
        LensModel::Opencv5,
        [420.0, 420.0, 481.0, 359.0],
        &[-0.05, 0.01, 0.0, 0.0, 0.0],
    )
    .unwrap()
}

/// A plane ring head.
fn plane_head() -> RingHead {
    RingHead::exact(
        camera(),
        LaserSurface::Plane {
            normal: Vector3::new(0.01, -0.02, 1.0).normalize(),
            distance: 150.0,
        },
    )
}

/// The half-angle of the cone head, 60 deg.
const CONE_HALF_ANGLE: f64 = std::f64::consts::FRAC_PI_3;

/// A cone ring head: its ring is not planar, a wall point at radius `r` lies `r cot(60 deg)`
/// (about 58 mm at the wall) ahead of the apex.
fn cone_head() -> RingHead {
    RingHead::exact(
        camera(),
        LaserSurface::Cone {
            apex: Vector3::new(1.0, -0.5, 150.0),
            axis: Vector3::new(0.01, -0.02, 1.0).normalize(),
            half_angle_rad: CONE_HALF_ANGLE,
        },
    )
}

/// How far ahead of the surface's reference (the apex of a cone) a wall point at radius `r`
/// lies, per unit radius: `cot(alpha)` for a cone, 0 for a plane.
fn axial_per_radius(head: &RingHead) -> f64 {
    match head.surface {
        LaserSurface::Plane { .. } => 0.0,
        LaserSurface::Cone { half_angle_rad, .. } => 1.0 / half_angle_rad.tan(),
    }
}

/// The wall radius from the head at `distance` along its path, head angle `theta`, for a
/// laser surface whose wall point at radius `r` lies `r * axial` ahead along the head axis:
/// the head starts 6 mm right and 4 mm above the pipe axis and drives along (cos yaw, 0,
/// sin yaw) in the pipe frame (x along the pipe, y up, z right).
fn wall_radius(distance: f64, theta: f64, axial: f64) -> f64 {
    let x = Vector3::new(YAW.cos(), 0.0, YAW.sin());
    let y = Vector3::y();
    let z = x.cross(&y);
    let h = Vector3::new(0.0, 4.0, 6.0) + x * distance;
    // The wall point is h + r u, u the ray's direction per unit radius (the pipe is a
    // cylinder, so only its y and z matter).
    let u = z * theta.cos() + y * theta.sin() + x * axial;
    // ((h_z + r u_z)/A)^2 + ((h_y + r u_y)/B)^2 = 1
    let (qa, qb) = (u.z / A, u.y / B);
    let (pa, pb) = (h.z / A, h.y / B);
    let a = qa * qa + qb * qb;
    let b = 2.0 * (pa * qa + pb * qb);
    let c = pa * pa + pb * pb - 1.0;
    (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
}

/// Records of frames `f{i}.png` at 40 mm steps, 720 rays each, the sector 250..280 deg hidden,
/// 0.05 px noise.
fn records(head: &RingHead, frames: usize, seed: u64) -> String {
    noisy_records(head, frames, seed, 0.05)
}

/// [`records`] with `noise_px` px of pixel noise.
fn noisy_records(head: &RingHead, frames: usize, seed: u64, noise_px: f64) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, noise_px).unwrap();
    let mut text = String::from(HEADER);
    for i in 0..frames {
        let d = 40.0 * i as f64;
        for k in 0..720 {
            let theta = TAU * f64::from(k) / 720.0;
            let deg = theta.to_degrees();
            // Rays 500..560: the sector 250..280 deg.
            if (500..560).contains(&k) {
                let _ = writeln!(text, "f{i}.png,{k},{deg},no_peak,,,,,,ring hidden");
                continue;
            }
            let r = wall_radius(d, theta, axial_per_radius(head));
            let px = head.pixel_of(theta, r).unwrap();
            let _ = writeln!(
                text,
                "f{i}.png,{k},{deg},ok,{},{},0,1,5,",
                px.x + noise.sample(&mut rng),
                px.y + noise.sample(&mut rng)
            );
        }
    }
    text
}

fn frames_csv(frames: usize) -> String {
    let mut t = String::from("frame,distance\n");
    for i in 0..frames {
        let _ = writeln!(t, "f{i}.png,{}", 40.0 * i as f64);
    }
    t
}

/// The pipe's own cross-section ovality (max-based, percent) through the pipe machinery.
fn true_ovality() -> f64 {
    let pts: Vec<SectionPoint> = (0..7200)
        .map(|k| {
            let t = TAU * f64::from(k) / 7200.0;
            SectionPoint {
                z: A * t.cos(),
                y: B * t.sin(),
            }
        })
        .collect();
    SectionGeometry::of_polygon("pipe", &pts, 180)
        .unwrap()
        .ovality
        .max_based_pct
}

#[test]
fn ovality_and_yaw_of_an_oval_offset_pipe_are_recovered() {
    let truth = true_ovality();
    // (head, pixel noise, tolerance on the corrected ovality, points): the cone's rays meet
    // its surface more obliquely, so the same pixel noise moves its radii further (and the
    // largest diameter, hence the max-based ovality, further up); without noise the cone's
    // geometry is as exact as the plane's.
    for (n, (head, noise_px, tolerance)) in [
        (plane_head(), 0.05, 0.08),
        (cone_head(), 0.05, 0.12),
        (cone_head(), 0.0, 0.01),
    ]
    .iter()
    .enumerate()
    {
        let images =
            parse_ring_records(&noisy_records(head, 6, n as u64, *noise_px), "rings.csv").unwrap();
        let frames = parse_frames(&frames_csv(6), "frames.csv").unwrap();
        let result = process_ring_scan(
            &images,
            "rings.csv",
            &frames,
            head,
            &RingScanOptions::new(100.0),
        )
        .unwrap();
        assert_eq!(result.frames.len(), 6);
        assert!(result.failures().is_empty(), "{:?}", result.failures());
        for f in &result.frames {
            assert_eq!(f.samples.len(), 720);
            assert_eq!(f.points(), 720 - 60);
            let pose = f.pose.as_ref().unwrap();
            assert!(
                (pose.theta_h.abs() - YAW).abs() < 0.002,
                "theta_h {}",
                pose.theta_h
            );
            assert!(pose.theta_v.abs() < 0.002, "theta_v {}", pose.theta_v);
            let corrected = f.corrected.as_ref().unwrap().ovality.max_based_pct;
            let uncorrected = f.uncorrected.as_ref().unwrap().ovality.max_based_pct;
            println!(
                "head {n} frame {}: ovality {uncorrected:.4} % as measured, {corrected:.4} % corrected, pipe {truth:.4} %",
                f.frame
            );
            // The hidden sector's chord costs a few hundredths of a point; the correction must
            // beat the ring as measured.
            assert!(
                (corrected - truth).abs() < *tolerance,
                "head {n}: {corrected} vs {truth}"
            );
            assert!((corrected - truth).abs() < (uncorrected - truth).abs());
            let offset = f.uncorrected.as_ref().unwrap().centroid;
            // The head is right of and above the axis: the centroid is left of and below it.
            assert!(offset.z < -5.0 && offset.y < -3.0, "{offset:?}");
        }
        let csv = String::from_utf8(result.frames_csv().unwrap()).unwrap();
        assert!(csv.starts_with("frame,distance,rays,points,"), "{csv}");
        assert_eq!(csv.lines().count(), 7);
    }
}

#[test]
fn missing_frames_and_frames_without_a_ring_say_so() {
    let head = &plane_head();
    let mut text = records(head, 2, 7);
    // f2.png: every ray hidden.
    for k in 0..720 {
        let _ = writeln!(
            text,
            "f2.png,{k},{},no_peak,,,,,,ring hidden",
            f64::from(k) / 2.0
        );
    }
    let images = parse_ring_records(&text, "rings.csv").unwrap();
    // A frames table without f1.png: an error naming the records' line.
    let frames = parse_frames("frame,distance\nf0.png,0\nf2.png,80\n", "frames.csv").unwrap();
    let e = process_ring_scan(
        &images,
        "rings.csv",
        &frames,
        head,
        &RingScanOptions::new(50.0),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("rings.csv:722") && e.contains("'f1.png' has no row"),
        "{e}"
    );
    // With f1.png and a frame that has no records at all.
    let frames = parse_frames(
        "frame,distance\nf0.png,0\nf1.png,40\nf2.png,80\nf3.png,120\n",
        "frames.csv",
    )
    .unwrap();
    let result = process_ring_scan(
        &images,
        "rings.csv",
        &frames,
        head,
        &RingScanOptions::new(30.0),
    )
    .unwrap();
    let hidden = result.frames[2].uncorrected.as_ref().unwrap_err();
    assert!(hidden.contains("no ring found"), "{hidden}");
    let none = result.frames[3].uncorrected.as_ref().unwrap_err();
    assert!(none.contains("no ring records"), "{none}");
    assert!(result.frames[0].pose.is_ok() && result.frames[1].pose.is_ok());
    assert!(
        result
            .failures()
            .iter()
            .any(|f| f.starts_with("frame f3.png: no ring"))
    );
    // A distance that is not a number names its cell.
    let e = parse_frames("frame,distance\nf0.png,x\n", "frames.csv")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("frames.csv:2") && e.contains("'distance'"),
        "{e}"
    );
}

/// The ring scan of `head` over six frames with a 100 mm pose baseline.
fn scan(head: &RingHead, seed: u64) -> laserprof_scan::ring_scan::RingScanResult {
    let images = parse_ring_records(&records(head, 6, seed), "rings.csv").unwrap();
    let frames = parse_frames(&frames_csv(6), "frames.csv").unwrap();
    process_ring_scan(
        &images,
        "rings.csv",
        &frames,
        head,
        &RingScanOptions::new(100.0),
    )
    .unwrap()
}

/// The PLY's vertices as rows of numbers (the reader checks the header's count and each row's
/// length).
fn ply_vertices(text: &str) -> Vec<Vec<f64>> {
    let cloud = read_ascii_cloud(text, Path::new("cloud.ply")).unwrap();
    assert_eq!(cloud.properties.len(), 11);
    cloud.vertices
}

/// How far (mm, along the radius) a cross-section point lies off the pipe's oval wall.
fn off_wall(z: f64, y: f64) -> f64 {
    let f = ((z / A).powi(2) + (y / B).powi(2)).sqrt();
    (f - 1.0) * z.hypot(y)
}

#[test]
fn clouds_map_and_report_hold_the_wall_for_plane_and_cone_heads() {
    use laserprof_scan::ring_scan::outputs::{RingOutputOptions, write_ring_outputs};
    for (n, head) in [plane_head(), cone_head()].iter().enumerate() {
        let result = scan(head, 10 + n as u64);
        let tmp = tempfile::tempdir().unwrap();
        let options = RingOutputOptions {
            dir: tmp.path().to_path_buf(),
            unit: "mm".into(),
            title: "rings.csv".into(),
        };
        let summary = write_ring_outputs(&result, &options, |p, b| std::fs::write(p, b)).unwrap();
        assert!(
            summary
                .iter()
                .any(|(k, v)| k == "frames with a pose" && v == "6")
        );
        let read = |name: &str| std::fs::read_to_string(tmp.path().join(name)).unwrap();

        // As measured: every ring point once, its radius the wall's at its distance and angle.
        let measured = ply_vertices(&read("ring_uncorrected.ply"));
        assert_eq!(measured.len(), 6 * (720 - 60));
        let axial = axial_per_radius(head);
        let worst_measured = measured
            .iter()
            .map(|v| {
                let frame = v[4] as usize - 1;
                let truth = wall_radius(40.0 * frame as f64, v[5].to_radians(), axial);
                (v[3] - truth).abs()
            })
            .fold(0.0, f64::max);
        // The pixel noise (0.05 px) is about 0.05 mm at the wall.
        assert!(worst_measured < 0.3, "head {n}: {worst_measured} mm");
        // x: the frame's distance plus the point's position along the head axis.
        for v in &measured {
            let ahead = v[0] - 40.0 * (v[4] - 1.0);
            let expected = v[3] * axial;
            assert!((ahead - expected).abs() < 1e-3, "{ahead} vs {expected}");
        }

        // Corrected: on the pipe's oval wall (about the rear ring's centroid, which the hidden
        // sector moves off the axis by a fraction of a millimetre).
        let corrected = ply_vertices(&read("ring_corrected.ply"));
        assert_eq!(corrected.len(), measured.len());
        let worst_wall = corrected
            .iter()
            .map(|v| off_wall(v[2], v[1]).abs())
            .fold(0.0, f64::max);
        println!(
            "head {n}: radius error as measured {worst_measured:.4} mm, off the wall corrected {worst_wall:.4} mm"
        );
        assert!(worst_wall < 0.6, "head {n}: {worst_wall} mm off the wall");
        for v in &corrected {
            assert!((v[3] - v[1].hypot(v[2])).abs() < 1e-5);
        }

        // The map: a row per frame, a column per ray, the hidden rays NaN, each cell the ring's
        // radius of its ray.
        let map = laserprof_scan::ring_scan::outputs::radius_map(&result);
        assert_eq!((map.width, map.height), (720, 6));
        let cells = map.channel("uncorrected").unwrap();
        let about_pipe = map.channel("corrected").unwrap();
        for (row, f) in result.frames.iter().enumerate() {
            for col in 0..720 {
                let cell = cells[row * 720 + col];
                let pipe_cell = about_pipe[row * 720 + col];
                if (500..560).contains(&col) {
                    assert!(cell.is_nan() && pipe_cell.is_nan());
                } else {
                    assert!((f64::from(cell) - f.samples[col].radius).abs() < 1e-4);
                    let p = f.corrected_points[col].unwrap();
                    assert!((f64::from(pipe_cell) - p.y.hypot(p.z)).abs() < 1e-3);
                }
            }
        }
        let exr = std::fs::read(tmp.path().join("ring_radius_map.exr")).unwrap();
        assert_eq!(exr, map.to_exr().unwrap());
        let png = image::open(tmp.path().join("ring_radius_map.png")).unwrap();
        assert_eq!((png.width(), png.height()), ((2 * 720 + 2) * 2, 6 * 2));

        // The report: the summary, the map and one table row per frame.
        let html = read("report.html");
        assert!(html.contains("<h2>Frames</h2>"), "head {n}");
        assert_eq!(html.matches("<tr><td class=\"l\">f").count(), 6);
        assert!(html.contains("data:image/png;base64,"));
        assert!(html.contains("ring_corrected.ply"));
    }
}

#[test]
fn encoder_counts_give_what_their_distances_give() {
    use laserprof_scan::ring_scan::parse_frame_counts;
    let head = plane_head();
    let images = parse_ring_records(&records(&head, 6, 3), "rings.csv").unwrap();
    // The dissertation's axial encoder: 900 pulses per turn of a 1.6 in wheel, per mm.
    let pulses_per_mm = 900.0 / (std::f64::consts::PI * 1.6 * 25.4);
    let mut counts = String::from("frame,counts\n");
    let mut distances = String::from("frame,distance\n");
    for i in 0..6 {
        let c = (40.0 * f64::from(i) * pulses_per_mm).round();
        let _ = writeln!(counts, "f{i}.png,{c}");
        let _ = writeln!(distances, "f{i}.png,{:?}", c / pulses_per_mm);
    }
    let by_counts = parse_frame_counts(&counts, "counts.csv", pulses_per_mm).unwrap();
    let by_distance = parse_frames(&distances, "frames.csv").unwrap();
    assert_eq!(by_counts, by_distance);
    let options = RingScanOptions::new(100.0);
    let a = process_ring_scan(&images, "rings.csv", &by_counts, &head, &options).unwrap();
    let b = process_ring_scan(&images, "rings.csv", &by_distance, &head, &options).unwrap();
    assert_eq!(a.frames_csv().unwrap(), b.frames_csv().unwrap());
    assert!(a.frames[5].distance > 199.5 && a.frames[5].distance < 200.5);

    // Counts that go back, or are not numbers, name their cell.
    for (text, wanted) in [
        ("frame,counts\nf0.png,100\nf1.png,99\n", "must not decrease"),
        ("frame,counts\nf0.png,100\nf1.png,inf\n", "'counts'"),
        ("frame,counts\nf0.png,100\nf1.png,NaN\n", "'counts'"),
    ] {
        let e = parse_frame_counts(text, "counts.csv", pulses_per_mm)
            .unwrap_err()
            .to_string();
        assert!(e.contains("counts.csv:3") && e.contains(wanted), "{e}");
    }
    let e = parse_frame_counts(&counts, "counts.csv", 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("counts.csv") && e.contains("positive"), "{e}");
    // A distance table is not a counts table.
    let e = parse_frame_counts(&distances, "frames.csv", 1.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame,counts"), "{e}");
}
