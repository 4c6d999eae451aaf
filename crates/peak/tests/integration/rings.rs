//! Radial extraction on ring images rendered by `laserprof_sim::rings` (a renderer of its own:
//! ray-cast truth, a pixel-integrated Gaussian cross-section perpendicular to the projected
//! curve, lens distortion, 8-bit quantisation), not on the extractor's radius-curve model.
//!
//! The figures of each scene:
//! `cargo test -p laserprof-peak --test integration rings:: -- --nocapture`

#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};

use laserprof_peak::rings::{
    RayRecord, RayStatus, RingOptions, extract_rings_batch, extract_rings_file,
};
use laserprof_peak::{Background, Channel, PeakError};
use laserprof_sim::encode::{ImageFormat, encode_raster};
use laserprof_sim::rings::{
    Cable, Highlight, Reflection, RingScene, RingTruth, Sector, render_laser_off, render_ring,
};
use laserprof_sim::stripes::RgbRaster;

/// The stripe tests' noise: 3 DN of read noise on 8 bits, a line of 200 DN.
const NOISE_DN: f64 = 3.0;
const LINE_DN: f64 = 200.0;

fn write(path: &Path, raster: &RgbRaster) {
    std::fs::write(path, encode_raster(raster, ImageFormat::Png8).unwrap()).unwrap();
}

/// The standard scene at the stripe tests' noise, uniform brightness.
fn stripe_noise_scene(sigma_px: f64) -> RingScene {
    let mut scene = RingScene::standard();
    scene.look.sigma_px = sigma_px;
    scene.look.read_noise = NOISE_DN / 255.0;
    scene.look.peak = LINE_DN / 255.0;
    scene.look.brightness_ratio = 1.0;
    scene
}

/// A faint red ring (0.35 of full scale, 2-fold) on a bright yellowish wall (0.8 at the
/// corners): the robot's lights on.
fn lit_wall_scene() -> RingScene {
    let mut scene = stripe_noise_scene(1.5);
    scene.look.peak = 0.35;
    scene.look.brightness_ratio = 2.0;
    scene.look.wall_light = 0.8;
    scene
}

/// Renders `scene`, writes it into `dir` as `name` and extracts its ring.
fn extract(
    dir: &Path,
    name: &str,
    scene: &RingScene,
    options: &RingOptions,
) -> (Vec<RayRecord>, RingTruth) {
    let frame = render_ring(scene, 7).unwrap();
    let path = dir.join(name);
    write(&path, &frame.image);
    (extract_rings_file(&path, options), frame.truth)
}

/// The rays' centre, from the first point found.
fn centre_of(records: &[RayRecord]) -> (f64, f64) {
    let r = records.iter().find(|r| r.point.is_some()).unwrap();
    let p = r.point.unwrap();
    let a = r.angle_deg.to_radians();
    (p.u - p.radius * a.cos(), p.v + p.radius * a.sin())
}

/// Distance from `(u, v)` to the true projected ring (every listed azimuth's image point, seen
/// or not, as a closed polyline).
fn distance_to_ring(truth: &RingTruth, (u, v): (f64, f64)) -> f64 {
    let points: Vec<[f64; 2]> = truth.points().iter().filter_map(|p| p.uv).collect();
    let mut best = f64::INFINITY;
    for k in 0..points.len() {
        let (a, b) = (points[k], points[(k + 1) % points.len()]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        if len2 > 100.0 {
            continue; // Not neighbours (the ring leaves the image between them).
        }
        let t = if len2 > 0.0 {
            (((u - a[0]) * dx + (v - a[1]) * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        best = best.min((u - a[0] - t * dx).hypot(v - a[1] - t * dy));
    }
    best
}

/// What a frame gave against its truth.
#[derive(Debug)]
struct Score {
    /// Rays on which the truth sees the ring.
    visible: usize,
    /// Of those, rays with a point.
    found: usize,
    /// RMS distance along the ray from the truth's crossing, over the rays with both.
    rms: f64,
    /// The largest distance of any point from the true ring.
    worst_off_ring: f64,
    /// Points on rays where the truth sees no ring.
    hidden_points: usize,
}

fn score(records: &[RayRecord], truth: &RingTruth) -> Score {
    let centre = centre_of(records);
    let (mut visible, mut found, mut sum_sq, mut worst, mut hidden) = (0, 0, 0.0, 0.0f64, 0);
    for r in records {
        let exact = truth.ray_intersection(centre, r.angle_deg);
        if let Some(p) = r.point {
            worst = worst.max(distance_to_ring(truth, (p.u, p.v)));
        }
        match (exact, r.point) {
            (Some((u, v)), Some(p)) => {
                visible += 1;
                found += 1;
                sum_sq += (p.u - u).powi(2) + (p.v - v).powi(2);
            }
            (Some(_), None) => visible += 1,
            (None, Some(_)) => hidden += 1,
            (None, None) => {}
        }
    }
    Score {
        visible,
        found,
        rms: (sum_sq / found.max(1) as f64).sqrt(),
        worst_off_ring: worst,
        hidden_points: hidden,
    }
}

fn assert_one_record_per_ray(records: &[RayRecord], rays: usize) {
    assert_eq!(records.len(), rays);
    for (k, r) in records.iter().enumerate() {
        assert_eq!(r.ray, k);
        assert_eq!(r.point.is_some(), r.status == RayStatus::Ok, "{r:?}");
        // A ray is off the ring only when its nearest peak lies beyond the gate (the message
        // gives the distance to 0.1 px).
        if let Some((nearest, gate)) = nearest_and_gate(&r.message) {
            assert!(nearest > gate - 0.05, "{r:?}");
        }
    }
}

/// The distance of the nearest peak and the gate from an `off_ring` message.
fn nearest_and_gate(message: &str) -> Option<(f64, f64)> {
    let rest = message.split("the nearest ").nth(1)?;
    let (nearest, rest) = rest.split_once(" px off the ring's curve (gate ")?;
    let gate = rest.split_once(" px)")?.0;
    Some((nearest.parse().ok()?, gate.parse().ok()?))
}

/// With a second ring in view: points on 95 % of the rays that see the ring, none more than
/// 2 px off it, and ray 0 names the second ring.
fn assert_ring_kept_and_second_named(records: &[RayRecord], s: &Score) {
    assert!(s.found * 100 >= s.visible * 95, "{s:?}");
    assert!(s.worst_off_ring <= 2.0, "{s:?}");
    assert!(
        records[0].message.contains("second ring"),
        "{}",
        records[0].message
    );
}

#[test]
fn radial_location_error_is_within_the_goal_at_the_stripe_tests_noise() {
    let dir = tempfile::tempdir().unwrap();
    for sigma in [1.5, 2.0] {
        let (records, truth) = extract(
            dir.path(),
            "ring.png",
            &stripe_noise_scene(sigma),
            &RingOptions::default(),
        );
        assert_one_record_per_ray(&records, 1080);
        let s = score(&records, &truth);
        println!("sigma {sigma} px, {NOISE_DN} DN noise, estimated centre: {s:?}");
        assert!(
            records[0].message.contains("(estimated"),
            "{}",
            records[0].message
        );
        assert!(s.visible > 1000, "{s:?}");
        assert!(s.found * 100 >= s.visible * 99, "{s:?}");
        assert!(s.rms <= 0.05, "{s:?}");
        assert!(s.worst_off_ring < 0.5, "{s:?}");
    }
}

#[test]
fn hidden_sectors_give_no_point_off_the_ring() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = stripe_noise_scene(1.5);
    scene.look.brightness_ratio = 4.0;
    scene.occlusions = vec![
        Sector {
            start_deg: 250.0,
            end_deg: 290.0,
        },
        Sector {
            start_deg: 20.0,
            end_deg: 35.0,
        },
        Sector {
            start_deg: 120.0,
            end_deg: 123.0,
        },
    ];
    let (records, truth) = extract(dir.path(), "hidden.png", &scene, &RingOptions::default());
    assert_one_record_per_ray(&records, 1080);
    let s = score(&records, &truth);
    println!("three hidden sectors: {s:?}");
    // Points on rays the truth calls hidden lie at the sectors' square-cut ends, where the
    // ring's light still reaches the ray (and on the ring, as asserted below).
    assert!(s.hidden_points * 10 <= 1080 - s.visible, "{s:?}");
    assert!(s.visible < 1000, "{s:?}");
    assert!(s.found * 100 >= s.visible * 95, "{s:?}");
    assert!(s.worst_off_ring <= 2.0, "{s:?}");
    // The rays without a point say why.
    assert!(
        records
            .iter()
            .filter(|r| r.point.is_none())
            .all(|r| !r.message.is_empty())
    );
}

#[test]
fn a_reflected_second_ring_is_left_out_and_said() {
    let dir = tempfile::tempdir().unwrap();
    let scene = stripe_noise_scene(1.5);
    let main = render_ring(&scene, 3).unwrap();
    // A reflection: the ring's own light, half as bright, scaled by 0.85 about the image's
    // centre (some 40 px inside the ring), added to the frame.
    let mut both = main.image.clone();
    let (w, h) = (both.width(), both.height());
    let background = scene.look.background * 255.0;
    let (cu, cv) = (479.5, 359.5);
    let data = both.as_mut_slice();
    for y in 0..h {
        for x in 0..w {
            let su = (cu + (x as f64 - cu) / 0.85).round();
            let sv = (cv + (y as f64 - cv) / 0.85).round();
            if su < 0.0 || sv < 0.0 || su >= w as f64 || sv >= h as f64 {
                continue;
            }
            let source = main.image.pixel(su as usize, sv as usize).unwrap();
            for (c, light) in source.iter().enumerate() {
                let at = (y * w + x) * 3 + c;
                data[at] = (data[at] + 0.5 * (light - background).max(0.0))
                    .round()
                    .min(255.0);
            }
        }
    }
    let path = dir.path().join("two.png");
    write(&path, &both);
    let records = extract_rings_file(&path, &RingOptions::default());
    assert_one_record_per_ray(&records, 1080);
    let s = score(&records, &main.truth);
    println!(
        "a reflection inside the ring: {s:?}; ray 0: {}",
        records[0].message
    );
    assert_ring_kept_and_second_named(&records, &s);
}

#[test]
fn a_ring_partly_off_the_image_and_a_centre_outside_it_give_records_that_say_so() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = stripe_noise_scene(1.5);
    // The principal point near the top-left corner: the ring leaves the image there.
    scene.camera.cx = 180.0;
    scene.camera.cy = 150.0;
    let (records, truth) = extract(dir.path(), "off.png", &scene, &RingOptions::default());
    assert_one_record_per_ray(&records, 1080);
    let s = score(&records, &truth);
    println!("ring partly off the image: {s:?}");
    // The image's centre lies outside the ring: the centre is estimated by coarse passes from
    // inside it, each from the last one's ellipse centre. It lands near the ring's own centre
    // (the mean of its true points, every azimuth's), where one pass from the mean of the arc
    // seen from outside had left it 27 px away.
    let ring: Vec<[f64; 2]> = truth.points().iter().filter_map(|p| p.uv).collect();
    let n = ring.len() as f64;
    let truth_centre = ring
        .iter()
        .fold((0.0, 0.0), |(u, v), p| (u + p[0] / n, v + p[1] / n));
    let centre = centre_of(&records);
    let off = (centre.0 - truth_centre.0).hypot(centre.1 - truth_centre.1);
    println!("estimated centre {centre:?}, the ring's {truth_centre:?}: {off:.2} px apart");
    assert!(off < 3.0, "{centre:?} against {truth_centre:?}");
    assert!(s.visible < 1000 && s.visible > 300, "{s:?}");
    assert!(s.found * 100 >= s.visible * 95, "{s:?}");
    assert!(s.worst_off_ring <= 2.0, "{s:?}");
    assert!(
        records
            .iter()
            .any(|r| r.message.contains("outside the image")),
        "no ray says the ring is outside the image"
    );
    // A centre outside the image: the rays that miss it say so, the others find the ring
    // where they cross it.
    let options = RingOptions {
        centre: Some((-80.0, 360.0)),
        ..RingOptions::default()
    };
    let path = dir.path().join("off.png");
    let records = extract_rings_file(&path, &options);
    assert_one_record_per_ray(&records, 1080);
    assert!(
        records[0]
            .message
            .contains("centre -80.000,360.000 (given)"),
        "{}",
        records[0].message
    );
    let missing = records
        .iter()
        .filter(|r| r.message.contains("does not cross the image"))
        .count();
    assert!(missing > 400, "{missing}");
    for r in records.iter().filter_map(|r| r.point) {
        assert!(distance_to_ring(&truth, (r.u, r.v)) <= 2.0, "{r:?}");
    }
}

#[test]
fn a_frame_without_a_ring_says_so_on_every_ray() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = stripe_noise_scene(1.5);
    scene.look.peak = 0.0;
    let (records, _) = extract(dir.path(), "dark.png", &scene, &RingOptions::default());
    assert_one_record_per_ray(&records, 1080);
    assert!(
        records.iter().all(|r| r.status == RayStatus::NoRing),
        "{:?}",
        records[5]
    );
    assert!(
        records[0].message.contains("the image's centre: no ring"),
        "{}",
        records[0].message
    );
    // Unreadable input: an error record on every ray, naming the file.
    let missing = dir.path().join("missing.png");
    let records = extract_rings_file(
        &missing,
        &RingOptions {
            rays: 90,
            ..RingOptions::default()
        },
    );
    assert_one_record_per_ray(&records, 90);
    assert!(
        records
            .iter()
            .all(|r| r.status == RayStatus::Error && r.message.contains("missing.png"))
    );
}

#[test]
fn hard_frames_uneven_ring_bright_edge_columns_and_a_faint_ring_on_a_lit_wall() {
    let dir = tempfile::tempdir().unwrap();
    // Brightness varying six-fold, two highlights, bright columns at both edges.
    let mut uneven = stripe_noise_scene(1.5);
    uneven.look.peak = 0.9;
    uneven.look.brightness_ratio = 6.0;
    uneven.look.highlights = vec![
        Highlight {
            azimuth_deg: 60.0,
            sigma_deg: 3.0,
            gain: 4.0,
        },
        Highlight {
            azimuth_deg: 200.0,
            sigma_deg: 5.0,
            gain: 2.0,
        },
    ];
    uneven.look.edge_columns = 3;
    uneven.look.edge_column_level = 0.7;
    let (records, truth) = extract(dir.path(), "uneven.png", &uneven, &RingOptions::default());
    let s = score(&records, &truth);
    println!("six-fold brightness, highlights, edge columns: {s:?}");
    assert!(s.found * 100 >= s.visible * 95, "{s:?}");
    assert!(s.worst_off_ring <= 2.0, "{s:?}");
    assert!(s.rms <= 0.1, "{s:?}");
    // A faint red ring on a bright yellowish wall (the robot's lights on): red alone is
    // outshone near the edge; the colour difference cancels the wall.
    let lit = lit_wall_scene();
    let difference = RingOptions {
        channel: "r-(g+b)/2".parse().unwrap(),
        ..RingOptions::default()
    };
    let (records, truth) = extract(dir.path(), "lit.png", &lit, &difference);
    let s = score(&records, &truth);
    println!("faint ring on a lit wall, r-(g+b)/2: {s:?}");
    assert!(s.found * 100 >= s.visible * 95, "{s:?}");
    assert!(s.worst_off_ring <= 2.0, "{s:?}");
    // The laser-off frame subtracted from red does as well.
    let off = render_laser_off(&lit, 11).unwrap();
    write(&dir.path().join("lit_off.png"), &off);
    let subtracted = RingOptions {
        background: Some(Background::Frame(dir.path().join("lit_off.png"))),
        ..RingOptions::default()
    };
    let records = extract_rings_file(&dir.path().join("lit.png"), &subtracted);
    let s = score(&records, &truth);
    println!("faint ring on a lit wall, red less the laser-off frame: {s:?}");
    assert!(s.found * 100 >= s.visible * 95, "{s:?}");
    assert!(s.worst_off_ring <= 2.0, "{s:?}");
}

#[test]
fn the_parallel_batch_gives_the_sequential_records_in_input_order() {
    let dir = tempfile::tempdir().unwrap();
    let mut paths: Vec<PathBuf> = Vec::new();
    for (k, ratio) in [1.0, 4.0, 8.0].into_iter().enumerate() {
        let mut scene = stripe_noise_scene(1.5);
        scene.look.brightness_ratio = ratio;
        scene.placement.offset_x = 10.0 * k as f64;
        let path = dir.path().join(format!("f{k}.png"));
        write(&path, &render_ring(&scene, k as u64).unwrap().image);
        paths.push(path);
    }
    paths.insert(1, dir.path().join("missing.png"));
    let options = RingOptions {
        rays: 360,
        channel: Channel::Red,
        ..RingOptions::default()
    };
    let sequential: Vec<Vec<RayRecord>> = paths
        .iter()
        .map(|p| extract_rings_file(p, &options))
        .collect();
    for jobs in [1, 2, 3] {
        let mut batch = Vec::new();
        extract_rings_batch(&paths, &options, jobs, |index, records| {
            assert_eq!(index, batch.len());
            batch.push(records);
            Ok::<(), PeakError>(())
        })
        .unwrap();
        assert_eq!(batch, sequential, "jobs {jobs}");
    }
    assert_eq!(sequential[1][0].status, RayStatus::Error);
    assert!(
        sequential[0]
            .iter()
            .filter(|r| r.status == RayStatus::Ok)
            .count()
            > 350
    );
    // Options out of range stop the batch before it starts, naming the range.
    let bad = RingOptions {
        gate: 0.0,
        ..options
    };
    let err = extract_rings_batch(&paths, &bad, 1, |_, _| Ok::<(), PeakError>(())).unwrap_err();
    assert!(err.to_string().contains("0.1..=100"), "{err}");
}

/// The hard frames: a reflection inside the whole ring and one outside part of it (a wet
/// invert, a shiny wall), a dark and a bright cable crossing the ring and the far pipe, the
/// mount hiding 250-290 degrees; `lit`: a faint ring on a bright yellowish wall (the robot's
/// lights on), else a six-fold uneven ring with highlights and bright edge columns.
fn hard_scene(lit: bool) -> RingScene {
    let mut scene = if lit {
        lit_wall_scene()
    } else {
        let mut uneven = stripe_noise_scene(1.5);
        uneven.look.peak = 0.9;
        uneven.look.brightness_ratio = 6.0;
        uneven.look.highlights = vec![Highlight {
            azimuth_deg: 60.0,
            sigma_deg: 3.0,
            gain: 3.0,
        }];
        uneven.look.edge_columns = 3;
        uneven.look.edge_column_level = 0.7;
        uneven
    };
    scene.occlusions = vec![Sector {
        start_deg: 250.0,
        end_deg: 290.0,
    }];
    scene.reflections = vec![
        Reflection {
            scale: 0.88,
            gain: 0.5,
            sigma_px: 2.5,
            sector: None,
        },
        Reflection {
            scale: 1.08,
            gain: 0.35,
            sigma_px: 3.0,
            sector: Some(Sector {
                start_deg: 180.0,
                end_deg: 240.0,
            }),
        },
    ];
    scene.cables = vec![
        Cable {
            path: [[560.0, 40.0], [700.0, 250.0], [820.0, 560.0]],
            width_px: 14.0,
            level: 0.0,
            laser_offset_px: None,
        },
        Cable {
            path: [[130.0, 150.0], [240.0, 215.0], [400.0, 300.0]],
            width_px: 10.0,
            level: 0.8,
            laser_offset_px: None,
        },
    ];
    scene
}

/// How the hard frames are read: red, or `r-(g+b)/2` on the lit wall, from an estimated
/// centre (on the lit wall the ring and its reflection each show alone on some rays, and the
/// curves found first mix the two).
fn hard_options(lit: bool) -> RingOptions {
    if lit {
        RingOptions {
            channel: "r-(g+b)/2".parse().unwrap(),
            ..RingOptions::default()
        }
    } else {
        RingOptions::default()
    }
}

#[test]
fn reflections_and_cables_give_no_point_off_the_ring() {
    let dir = tempfile::tempdir().unwrap();
    for lit in [false, true] {
        let scene = hard_scene(lit);
        let (records, truth) = extract(dir.path(), "hard.png", &scene, &hard_options(lit));
        assert_one_record_per_ray(&records, 1080);
        let s = score(&records, &truth);
        let count = |status: RayStatus| records.iter().filter(|r| r.status == status).count();
        println!(
            "reflections and cables{}: {s:?}; no_peak {}, off_ring {}; ray 0: {}",
            if lit {
                ", faint ring on a lit wall"
            } else {
                ""
            },
            count(RayStatus::NoPeak),
            count(RayStatus::OffRing),
            records[0].message
        );
        assert!(s.visible > 850 && s.visible < 1000, "{s:?}");
        assert_ring_kept_and_second_named(&records, &s);
        // Behind the cables a lone ray whose peak the curve passes within the gate gives no
        // point (an isolated point): on the lit wall 5 rays did, up to 1.9 px off the ring.
        assert!(s.hidden_points <= 2, "{s:?}");
        assert!(
            records[0].message.contains("(estimated"),
            "{}",
            records[0].message
        );
        let (u, v) = centre_of(&records);
        assert!(
            (u - scene.camera.cx).hypot(v - scene.camera.cy) < 1.0,
            "centre {u},{v}"
        );
    }
    // A bright cable running along the ring for some 40 degrees before it crosses it: beside
    // the ring its flank merges with the ring's peak, and those rays give off_ring, never a
    // point off the ring.
    let mut along = hard_scene(false);
    along.cables[1].path = [[100.0, 400.0], [260.0, 200.0], [450.0, 30.0]];
    let (records, truth) = extract(dir.path(), "along.png", &along, &RingOptions::default());
    let s = score(&records, &truth);
    println!("a bright cable along the ring: {s:?}");
    assert!(s.found * 100 >= s.visible * 85, "{s:?}");
    assert!(s.worst_off_ring <= 2.0, "{s:?}");
}

/// Cables that cross the laser's plane show the ring on their sheath, displaced from the
/// wall's ring (the parallax of a cable in front of the wall): a bright arc across the cable,
/// on rays where the wall's own ring is hidden. Those rays give `off_ring` or `no_peak`, never
/// a point more than 2 px off the wall's ring.
#[test]
fn cables_in_the_laser_plane_give_no_point_off_the_wall() {
    let dir = tempfile::tempdir().unwrap();
    for lit in [false, true] {
        let plain = hard_scene(lit);
        // Rays whose nearest peak lies about `offset` px off the ring's curve (as their
        // message says): the arcs on the cables.
        let arc_rays = |records: &[RayRecord], offset: f64| {
            records
                .iter()
                .filter(|r| r.status == RayStatus::OffRing)
                .filter_map(|r| {
                    let after = r.message.split("the nearest ").nth(1)?;
                    after.split(' ').next()?.parse::<f64>().ok()
                })
                .filter(|off| (off - offset.abs()).abs() <= 1.5)
                .count()
        };
        let (records, _) = extract(dir.path(), "plain.png", &plain, &hard_options(lit));
        for offset in [6.0, -8.0] {
            let arcs_plain = arc_rays(&records, offset);
            let mut scene = plain.clone();
            for cable in &mut scene.cables {
                cable.laser_offset_px = Some(offset);
            }
            let (lit_records, truth) = extract(dir.path(), "lit.png", &scene, &hard_options(lit));
            assert_one_record_per_ray(&lit_records, 1080);
            let s = score(&lit_records, &truth);
            let arcs = arc_rays(&lit_records, offset);
            println!(
                "cables in the laser plane, {offset} px{}: {s:?}; off_ring about {offset} px \
                 off on {arcs} rays (without the light on the cables {arcs_plain})",
                if lit { ", lit wall" } else { "" }
            );
            // The arcs on the cables are seen, as peaks off the ring's curve.
            assert!(arcs >= arcs_plain + 10, "{arcs} {arcs_plain}");
            // And no lone ray behind them keeps a peak the curve passes (an isolated point):
            // on the lit wall 4 and 5 rays did.
            assert!(s.hidden_points <= 2, "{s:?}");
            assert_ring_kept_and_second_named(&lit_records, &s);
        }
    }
}

/// The simple ray centre-of-mass extractor of open in-pipe ring scanners, as a baseline: on
/// each ray from `centre` (red sampled bilinearly every pixel), the intensity centroid of the
/// samples above half-way from the ray's median to its maximum.
fn centroid_baseline(image: &RgbRaster, centre: (f64, f64), rays: usize) -> Vec<(f64, f64)> {
    let (w, h) = (image.width() as f64, image.height() as f64);
    let red = |u: f64, v: f64| {
        let (x0, y0) = (u.floor(), v.floor());
        let (fx, fy) = (u - x0, v - y0);
        let at = |x: f64, y: f64| image.pixel(x as usize, y as usize).map_or(0.0, |p| p[0]);
        (at(x0, y0) * (1.0 - fx) + at(x0 + 1.0, y0) * fx) * (1.0 - fy)
            + (at(x0, y0 + 1.0) * (1.0 - fx) + at(x0 + 1.0, y0 + 1.0) * fx) * fy
    };
    (0..rays)
        .filter_map(|k| {
            let a = (360.0 * k as f64 / rays as f64).to_radians();
            let (dx, dy) = (a.cos(), -a.sin());
            let profile: Vec<(f64, f64)> = (1..)
                .map(f64::from)
                .map(|r| (r, centre.0 + r * dx, centre.1 + r * dy))
                .take_while(|(_, u, v)| *u >= 0.0 && *v >= 0.0 && *u <= w - 1.0 && *v <= h - 1.0)
                .map(|(r, u, v)| (r, red(u, v)))
                .collect();
            if profile.len() < 3 {
                return None;
            }
            let mut sorted: Vec<f64> = profile.iter().map(|p| p.1).collect();
            sorted.sort_by(f64::total_cmp);
            let (median, max) = (sorted[sorted.len() / 2], sorted[sorted.len() - 1]);
            let threshold = 0.5 * (median + max);
            let (sum, moment) = profile
                .iter()
                .filter(|p| p.1 > threshold)
                .fold((0.0, 0.0), |(s, m), p| {
                    (s + p.1 - threshold, m + (p.1 - threshold) * p.0)
                });
            (sum > 0.0).then(|| {
                let r = moment / sum;
                (centre.0 + r * dx, centre.1 + r * dy)
            })
        })
        .collect()
}

#[test]
fn the_ray_centroid_baseline_puts_points_off_the_ring_where_ours_puts_none() {
    let dir = tempfile::tempdir().unwrap();
    let scene = hard_scene(false);
    let frame = render_ring(&scene, 7).unwrap();
    let path = dir.path().join("hard.png");
    write(&path, &frame.image);
    let centre = (scene.camera.cx, scene.camera.cy);
    let ours: Vec<(f64, f64)> = extract_rings_file(
        &path,
        &RingOptions {
            centre: Some(centre),
            ..RingOptions::default()
        },
    )
    .iter()
    .filter_map(|r| r.point.map(|p| (p.u, p.v)))
    .collect();
    let baseline = centroid_baseline(&frame.image, centre, 1080);
    let off = |points: &[(f64, f64)]| {
        points
            .iter()
            .filter(|p| distance_to_ring(&frame.truth, **p) > 2.0)
            .count()
    };
    let (ours_off, base_off) = (off(&ours), off(&baseline));
    println!(
        "reflections, cables, uneven ring, edge columns: ray centroid {base_off} of {} points \
         more than 2 px off the ring; ours {ours_off} of {}",
        baseline.len(),
        ours.len()
    );
    assert_eq!(ours_off, 0);
    assert!(ours.len() >= 850, "{}", ours.len());
    assert!(
        base_off * 5 >= baseline.len(),
        "{base_off} of {}",
        baseline.len()
    );
}

#[test]
fn a_centre_outside_the_ring_keeps_the_nearer_crossing_and_names_the_other() {
    let dir = tempfile::tempdir().unwrap();
    let scene = stripe_noise_scene(1.5);
    let frame = render_ring(&scene, 7).unwrap();
    let path = dir.path().join("ring.png");
    write(&path, &frame.image);
    // Beside the ring inside the image, and above the image.
    for centre in [(899.5, 359.5), (479.5, -250.0)] {
        let options = RingOptions {
            centre: Some(centre),
            ..RingOptions::default()
        };
        let records = extract_rings_file(&path, &options);
        assert_one_record_per_ray(&records, 1080);
        let (mut crossing, mut kept_nearer) = (0, 0);
        for r in &records {
            let nearer = frame.truth.ray_intersection(centre, r.angle_deg);
            crossing += usize::from(nearer.is_some());
            let Some(p) = r.point else {
                continue;
            };
            assert!(distance_to_ring(&frame.truth, (p.u, p.v)) <= 2.0, "{r:?}");
            // The other crossing, named by its u, v, lies on the ring too.
            let other = r.message.split("the other crossing at ").nth(1).unwrap();
            let (u, rest) = other.split_once(',').unwrap();
            let v = rest.split_once(' ').unwrap().0;
            let other_uv = (u.parse().unwrap(), v.parse().unwrap());
            assert!(distance_to_ring(&frame.truth, other_uv) <= 2.0, "{r:?}");
            if let Some((u, v)) = nearer
                && (p.u - u).hypot(p.v - v) <= 2.0
            {
                kept_nearer += 1;
            }
        }
        let found = records.iter().filter(|r| r.point.is_some()).count();
        println!(
            "centre {centre:?} outside the ring: {found} points, {kept_nearer} at the nearer \
             crossing, of {crossing} rays crossing the ring; ray 0: {}",
            records[0].message
        );
        assert!(crossing > 100, "{crossing}");
        assert_eq!(kept_nearer, found);
        assert!(found * 100 >= crossing * 95, "{found} of {crossing}");
        assert!(
            records
                .iter()
                .any(|r| r.status == RayStatus::NoPeak && r.message.contains("misses the ring")),
            "no ray says it misses the ring"
        );
        assert!(
            !records[0].message.contains("second ring"),
            "{}",
            records[0].message
        );
    }
}

/// Frames as many in-pipe cameras store them: baseline JPEG (the image crate's encoder,
/// colour subsampled), which the renderer's model does not include: blocking and ringing
/// around the thin ring, colour smeared across it. The clean frame, the hard frame with
/// reflections and cables, and the faint ring on a lit wall read by `r-(g+b)/2`.
#[test]
fn jpeg_frames_keep_the_ring_and_put_no_point_off_it() {
    let dir = tempfile::tempdir().unwrap();
    let lit = lit_wall_scene();
    let cases = [
        ("clean", stripe_noise_scene(1.5), RingOptions::default()),
        (
            "reflections and cables",
            hard_scene(false),
            hard_options(false),
        ),
        ("faint ring on a lit wall", lit, hard_options(true)),
    ];
    for quality in [90, 75] {
        for (name, scene, options) in &cases {
            let frame = render_ring(scene, 7).unwrap();
            let path = dir.path().join("frame.jpg");
            let jpeg = encode_raster(&frame.image, ImageFormat::Jpeg { quality }).unwrap();
            std::fs::write(&path, jpeg).unwrap();
            let records = extract_rings_file(&path, options);
            assert_one_record_per_ray(&records, 1080);
            let s = score(&records, &frame.truth);
            println!("JPEG quality {quality}, {name}: {s:?}");
            assert!(s.found * 100 >= s.visible * 95, "{quality} {name}: {s:?}");
            assert!(s.worst_off_ring <= 2.0, "{quality} {name}: {s:?}");
            if *name == "clean" {
                // The accuracy goal at the stripe tests' noise holds through the compression.
                assert!(s.rms <= 0.05, "{quality}: {s:?}");
            }
        }
    }
}
