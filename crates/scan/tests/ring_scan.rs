//! Ring scans on simulated frames: a plane ring head driven straight down an oval
//! pipe off its axis and yawed 3 deg, its ring pixels projected from the wall with noise and an
//! occluded sector; the frames' ovality (through the pose from the rings' offsets) is that of
//! the pipe's cross-section.

// Test helpers outside #[test] functions may unwrap: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::TAU;
use std::fmt::Write as _;

use laserprof_camera::ring_records::parse_ring_records;
use laserprof_camera::{LaserSurface, LensModel, PinholeCamera, RingHead};
use laserprof_pipe::SectionGeometry;
use laserprof_pipe::SectionPoint;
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

/// A plane ring head (a cone's ring is not planar: its wall points lie `r cot(alpha)` ahead
/// of the apex, which this planar simulation does not model).
fn heads() -> Vec<RingHead> {
    let camera = PinholeCamera::new(
        960,
        720,
        LensModel::Opencv5,
        [420.0, 420.0, 481.0, 359.0],
        &[-0.05, 0.01, 0.0, 0.0, 0.0],
    )
    .unwrap();
    vec![RingHead::exact(
        camera,
        LaserSurface::Plane {
            normal: Vector3::new(0.01, -0.02, 1.0).normalize(),
            distance: 150.0,
        },
    )]
}

/// The wall radius from the head at `distance` along its path, head angle `theta`: the head
/// starts 6 mm right and 4 mm above the pipe axis and drives along (cos yaw, 0, sin yaw) in the
/// pipe frame (x along the pipe, y up, z right).
fn wall_radius(distance: f64, theta: f64) -> f64 {
    let x = Vector3::new(YAW.cos(), 0.0, YAW.sin());
    let y = Vector3::y();
    let z = x.cross(&y);
    let h = Vector3::new(0.0, 4.0, 6.0) + x * distance;
    let u = z * theta.cos() + y * theta.sin();
    // ((h_z + r u_z)/A)^2 + ((h_y + r u_y)/B)^2 = 1
    let (qa, qb) = (u.z / A, u.y / B);
    let (pa, pb) = (h.z / A, h.y / B);
    let a = qa * qa + qb * qb;
    let b = 2.0 * (pa * qa + pb * qb);
    let c = pa * pa + pb * pb - 1.0;
    (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
}

/// Records of frames `f{i}.png` at 40 mm steps, 720 rays each, the sector 250..280 deg hidden,
/// 0.05 px noise; frame `hidden` (if asked) has its whole ring hidden.
fn records(head: &RingHead, frames: usize, seed: u64) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.05).unwrap();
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
            let px = head.pixel_of(theta, wall_radius(d, theta)).unwrap();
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
    for (n, head) in heads().iter().enumerate() {
        let images = parse_ring_records(&records(head, 6, n as u64), "rings.csv").unwrap();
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
            assert!((corrected - truth).abs() < 0.08, "{corrected} vs {truth}");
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
    let head = &heads()[0];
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
