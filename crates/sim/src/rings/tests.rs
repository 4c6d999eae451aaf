use super::*;
use nalgebra::Rotation3;

/// A noise-free 16-bit scene: no background, no noise, so every DN is laser light.
fn clean(mut scene: RingScene, sigma_px: f64) -> RingScene {
    scene.look = RingLook {
        sigma_px,
        background: 0.0,
        read_noise: 0.0,
        bit_depth: 16,
        ..RingLook::default()
    };
    scene
}

/// An oval, offset, tilted pipe seen through a distorted lens, with a tilted laser plane.
fn oblique() -> RingScene {
    RingScene {
        pipe: Pipe {
            semi_axes: [165.0, 140.0],
            orientation_deg: 25.0,
            joints: Vec::new(),
            dents: Vec::new(),
        },
        placement: PipePlacement {
            offset_x: 12.0,
            offset_y: -9.0,
            yaw_deg: 3.0,
            pitch_deg: -2.0,
            travel: 0.0,
        },
        laser: RingLaser::Plane {
            normal: Vector3::new(0.03, -0.02, 1.0),
            offset: 290.0,
        },
        ..RingScene::standard()
    }
}

/// Bilinear sample of the red channel at `(u, v)`.
fn bilinear(image: &RgbRaster, u: f64, v: f64) -> f64 {
    let (x0, y0) = (u.floor(), v.floor());
    let (fx, fy) = (u - x0, v - y0);
    let at = |x: f64, y: f64| image.pixel(x as usize, y as usize).map_or(0.0, |p| p[0]);
    (at(x0, y0) * (1.0 - fx) + at(x0 + 1.0, y0) * fx) * (1.0 - fy)
        + (at(x0, y0 + 1.0) * (1.0 - fx) + at(x0 + 1.0, y0 + 1.0) * fx) * fy
}

/// The image's intensity-weighted centre along the curve's normal at the truth point of
/// `azimuth_deg`, as a signed offset from it (px).
fn ridge_offset(frame: &RingFrame, azimuth_deg: f64) -> f64 {
    let truth = &frame.truth;
    let sigma = truth.scene().look.sigma_px;
    ridge_offset_of(
        &frame.image,
        |a| truth.point_at(a).uv.unwrap(),
        sigma,
        azimuth_deg,
    )
}

/// [`ridge_offset`] of any image and curve `uv(azimuth)`.
fn ridge_offset_of(
    image: &RgbRaster,
    uv: impl Fn(f64) -> [f64; 2],
    sigma: f64,
    azimuth_deg: f64,
) -> f64 {
    let p = uv(azimuth_deg);
    let before = uv(azimuth_deg - 0.01);
    let after = uv(azimuth_deg + 0.01);
    let (tx, ty) = (after[0] - before[0], after[1] - before[1]);
    let len = tx.hypot(ty);
    let (nx, ny) = (-ty / len, tx / len);
    let reach = 4.0 * sigma + 2.0;
    let (mut sum, mut moment) = (0.0, 0.0);
    let steps = (reach / 0.02) as i32;
    for k in -steps..=steps {
        let t = f64::from(k) * 0.02;
        let value = bilinear(image, p[0] + nx * t, p[1] + ny * t);
        sum += value;
        moment += value * t;
    }
    moment / sum
}

#[test]
fn a_centred_plane_in_a_circular_pipe_lights_the_radius_everywhere() {
    let scene = RingScene::standard();
    let truth = scene.truth().unwrap();
    assert_eq!(truth.points().len(), 1080);
    for p in truth.points() {
        assert!(p.is_visible(), "{p:?}");
        assert!((p.radius - 150.0).abs() < 1e-9, "{p:?}");
        let wall = p.wall.unwrap();
        assert!((wall.z - 280.0).abs() < 1e-9, "{wall:?}");
    }
}

#[test]
fn the_projection_matches_the_closed_form_of_a_centred_ring() {
    // A second derivation of the image: a circle of radius R at depth z, centred on the
    // optical axis, images at radius f r (1 + k1 r^2 + k2 r^4), r = R / z.
    let scene = RingScene::standard();
    let truth = scene.truth().unwrap();
    let k = &scene.camera;
    let r = 150.0 / 280.0;
    let rd = r * (1.0 + k.distortion.k1 * r * r + k.distortion.k2 * r.powi(4));
    for p in truth.points().iter().step_by(37) {
        let [u, v] = p.uv.unwrap();
        let a = p.azimuth_deg.to_radians();
        assert!((u - (k.cx + k.fx * rd * a.cos())).abs() < 1e-7, "{p:?}");
        assert!((v - (k.cy - k.fy * rd * a.sin())).abs() < 1e-7, "{p:?}");
    }
}

#[test]
fn the_ridge_centre_across_the_curve_is_the_truth_at_several_widths() {
    for (scene, sigma) in [
        (RingScene::standard(), 1.0),
        (oblique(), 1.0),
        (oblique(), 2.0),
        (oblique(), 3.5),
    ] {
        let frame = render_ring(&clean(scene, sigma), 1).unwrap();
        let mut worst: f64 = 0.0;
        for azimuth in (0..360).step_by(7) {
            let offset = ridge_offset(&frame, f64::from(azimuth) + 0.3);
            worst = worst.max(offset.abs());
        }
        eprintln!("sigma {sigma}: worst ridge offset {worst:.5} px");
        assert!(worst < 0.01, "sigma {sigma}: worst offset {worst} px");
    }
}

#[test]
fn an_occluded_sector_has_no_ring_light_and_no_visible_truth() {
    let mut scene = clean(oblique(), 1.5);
    scene.occlusions = vec![Sector {
        start_deg: 250.0,
        end_deg: 290.0,
    }];
    let frame = render_ring(&scene, 2).unwrap();
    let truth = &frame.truth;
    for p in truth.points() {
        let inside = (250.0..=290.0).contains(&p.azimuth_deg);
        assert_eq!(p.is_visible(), !inside, "{p:?}");
    }
    // Around the hidden curve, beyond the band's reach from the sector's ends: no light.
    for azimuth in 258..=282 {
        let [u, v] = truth.point_at(f64::from(azimuth)).uv.unwrap();
        for dy in -6..=6 {
            for dx in -6..=6 {
                let x = (u.round() as i64 + dx) as usize;
                let y = (v.round() as i64 + dy) as usize;
                let value = frame.image.pixel(x, y).unwrap();
                assert_eq!(value, [0.0; 3], "light at ({x}, {y}), azimuth {azimuth}");
            }
        }
    }
    // Outside it the ring is lit.
    let [u, v] = truth.point_at(300.0).uv.unwrap();
    let lit = frame
        .image
        .pixel(u.round() as usize, v.round() as usize)
        .unwrap();
    assert!(lit[0] > 0.1 * 65535.0 * scene.look.peak / 4.0, "{lit:?}");
}

#[test]
fn an_oval_pipe_gives_the_analytic_radii() {
    let (a, b, orientation) = (170.0, 120.0, 35.0);
    let scene = RingScene {
        pipe: Pipe {
            semi_axes: [a, b],
            orientation_deg: orientation,
            joints: Vec::new(),
            dents: Vec::new(),
        },
        ..RingScene::standard()
    };
    let truth = scene.truth().unwrap();
    for p in truth.points().iter().step_by(11) {
        // Camera and laser centred and square to the axis: the laser ray of azimuth a runs
        // along the cross-section angle a.
        let psi = (p.azimuth_deg - orientation).to_radians();
        let expected = a * b / ((b * psi.cos()).powi(2) + (a * psi.sin()).powi(2)).sqrt();
        assert!((p.radius - expected).abs() < 1e-8, "{p:?} vs {expected}");
        assert!((truth.radius_at(p.azimuth_deg).unwrap() - expected).abs() < 1e-8);
        assert!((scene.pipe.radius(p.azimuth_deg, 280.0) - expected).abs() < 1e-12);
    }
    // The longest radius lies along the orientation, the shortest across it.
    assert!((truth.radius_at(orientation).unwrap() - a).abs() < 1e-8);
    assert!((truth.radius_at(orientation + 90.0).unwrap() - b).abs() < 1e-8);
}

#[test]
fn an_image_ray_crosses_the_ring_on_the_ray_and_on_the_curve() {
    let mut scene = oblique();
    scene.occlusions = vec![Sector {
        start_deg: 80.0,
        end_deg: 100.0,
    }];
    let truth = scene.truth().unwrap();
    let centre = (470.0, 372.0);
    let fine: Vec<[f64; 2]> = (0..36_000)
        .filter_map(|i| truth.point_at(f64::from(i) * 0.01).uv)
        .collect();
    let mut hidden = 0;
    for k in 0..72 {
        let angle = f64::from(k) * 5.0 + 0.7;
        let Some((u, v)) = truth.ray_intersection(centre, angle) else {
            hidden += 1;
            continue;
        };
        // On the ray: perpendicular distance 0, in front of the centre.
        let (s, c) = angle.to_radians().sin_cos();
        let (du, dv) = (u - centre.0, v - centre.1);
        assert!((du * -s - dv * c).abs() < 1e-6, "angle {angle}: ({u}, {v})");
        assert!(du * c - dv * s > 0.0);
        // On the curve: within 1e-4 px of the polyline through the truth every 0.01 degree
        // (whose chords depart from the curve by under 1e-5 px).
        let nearest = (0..fine.len())
            .map(|i| {
                point_segment(u, v, fine[i], fine[(i + 1) % fine.len()])
                    .0
                    .sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 1e-4, "angle {angle}: {nearest}");
    }
    // Rays through the occluded sector (about 80..100 degrees of azimuth) give nothing.
    assert!((3..=6).contains(&hidden), "{hidden}");
    assert!(truth.ray_intersection(centre, 90.0).is_none());
    // From outside the ring, pointing away from it: no crossing.
    assert!(truth.ray_intersection((5.0, 5.0), 135.0).is_none());
}

#[test]
fn a_calibration_pipe_lights_its_diameter() {
    let placement = PipePlacement {
        offset_x: 8.0,
        offset_y: 5.0,
        ..PipePlacement::default()
    };
    let base = RingScene::standard();
    let scene = RingScene::calibration_pipe(base.camera, base.laser, 254.0, placement);
    let truth = scene.truth().unwrap();
    for p in truth.points().iter().step_by(13) {
        assert!((p.radius - 127.0).abs() < 1e-9, "{p:?}");
        // The wall point is 127 from the offset axis.
        let w = p.wall.unwrap();
        assert!(((w.x - 8.0).hypot(w.y - 5.0) - 127.0).abs() < 1e-9, "{w:?}");
    }
}

#[cfg(feature = "images")]
mod board {
    use super::*;
    use crate::chessboard::{Look, test_board_9x6};

    fn scene() -> RingBoardScene {
        let board = test_board_9x6();
        let rotation = *Rotation3::from_axis_angle(&Vector3::x_axis(), 35f64.to_radians()).matrix();
        let centre = Vector3::new(4.0, 6.0, 300.0);
        RingBoardScene {
            camera: RingScene::standard().camera,
            board,
            pose: CameraPose {
                rotation,
                translation: centre - rotation * board.centre(),
            },
            laser: RingLaser::Plane {
                normal: Vector3::z(),
                offset: 300.0,
            },
            board_look: Look {
                noise_counts: 0.0,
                blur_px: 0.0,
                vignetting: 0.0,
                bit_depth: 16,
                supersample: 4,
                ..Look::default()
            },
            // Dim enough not to clip on the light squares (0.85 of full scale).
            look: RingLook {
                sigma_px: 1.5,
                peak: 0.12,
                bit_depth: 16,
                brightness_ratio: 1.0,
                ..RingLook::default()
            },
            azimuths: 720,
        }
    }

    #[test]
    fn the_ring_on_a_board_lies_on_both_planes_and_is_drawn_where_the_truth_says() {
        let scene = scene();
        let view = render_ring_board(&scene, 3).unwrap();
        assert_eq!(view.corners.len(), 54);
        let normal = scene.pose.rotation * Vector3::z();
        let seen: Vec<&RingPoint> = view.ring.iter().filter(|p| p.is_visible()).collect();
        // A plane crossing a board: two stretches of the ring (right and left of the axis).
        assert!(seen.len() > 60, "{}", seen.len());
        for p in &seen {
            let w = p.wall.unwrap();
            assert!((w.z - 300.0).abs() < 1e-9, "{w:?}");
            assert!(
                normal.dot(&(w - scene.pose.translation)).abs() < 1e-9,
                "{w:?}"
            );
        }
        // The twin without the laser subtracted leaves the ridge, centred on the truth.
        let mut diff = view.laser_on.clone();
        for (d, off) in diff
            .as_mut_slice()
            .iter_mut()
            .zip(view.laser_off.as_slice())
        {
            *d -= off;
        }
        let rays = LaserRays::new(&scene.laser).unwrap();
        let lens = Camera {
            intrinsics: scene.camera,
            pose: CameraPose {
                rotation: Matrix3::identity(),
                translation: Vector3::zeros(),
            },
        };
        let uv = |a: f64| scene.point(&rays, &lens, a).uv.unwrap();
        // Inside a light square the ring is uniform: check its centre at a few azimuths.
        let mut checked = 0;
        for p in seen.iter().step_by(5) {
            let inside = |a: f64| scene.point(&rays, &lens, a).is_visible();
            let a = p.azimuth_deg;
            if !(inside(a - 3.0) && inside(a + 3.0)) {
                continue;
            }
            let w = p.wall.unwrap();
            let b = scene.pose.to_world(&w);
            let light = |x: f64, y: f64| {
                scene.board.reflectance(x, y, &scene.board_look) == Some(scene.board_look.light)
            };
            // Away from square edges by more than the band (in board units, 4 mm).
            if !(light(b.x - 4.0, b.y) && light(b.x + 4.0, b.y) && light(b.x, b.y)) {
                continue;
            }
            let offset = ridge_offset_of(&diff, uv, scene.look.sigma_px, a);
            assert!(offset.abs() < 0.01, "azimuth {a}: {offset}");
            checked += 1;
        }
        assert!(checked >= 3, "{checked}");
        // Far from the ring the two images agree (no noise here).
        let far = view.corners[0];
        let (x, y) = (far[0].round() as usize, far[1].round() as usize);
        assert_eq!(view.laser_on.pixel(x, y), view.laser_off.pixel(x, y));
    }
}

#[test]
fn the_lit_wall_edge_columns_highlights_and_dimming_show_where_the_look_says() {
    let mut scene = RingScene::standard();
    scene.look = RingLook {
        // Dim enough that the highlight does not clip.
        peak: 0.2,
        read_noise: 0.0,
        wall_light: 0.5,
        edge_columns: 2,
        edge_column_level: 0.3,
        highlights: vec![Highlight {
            azimuth_deg: 30.0,
            sigma_deg: 2.0,
            gain: 3.0,
        }],
        ..RingLook::default()
    };
    let frame = render_ring(&scene, 4).unwrap();
    let laser_off = render_laser_off(&scene, 4).unwrap();
    let at = |image: &RgbRaster, x: usize, y: usize| image.pixel(x, y).unwrap();
    // A yellowish wall, bright toward the corners, dark in the middle (the far pipe).
    let corner = at(&laser_off, 20, 20);
    let middle = at(&laser_off, 480, 360);
    assert!(corner[0] > middle[0] + 80.0, "{corner:?} {middle:?}");
    assert!(corner[0] > corner[1] && corner[1] > corner[2], "{corner:?}");
    // Bright columns at both edges only.
    assert!(at(&laser_off, 0, 360)[2] > at(&laser_off, 2, 360)[2] + 60.0);
    assert!(at(&laser_off, 959, 360)[2] > at(&laser_off, 957, 360)[2] + 60.0);
    // The ring: four times dimmer at its dimmest azimuth, four times brighter in the highlight.
    let ring = |a: f64| {
        let [u, v] = frame.truth.point_at(a).uv.unwrap();
        let (x, y) = (u.round() as usize, v.round() as usize);
        at(&frame.image, x, y)[0] - at(&laser_off, x, y)[0]
    };
    let (dim, bright, highlight) = (ring(250.0), ring(70.0), ring(30.0));
    assert!(bright > 2.5 * dim, "{bright} {dim}");
    assert!(highlight > 3.0 * ring(40.0), "{highlight}");
    // Grey: one channel, the three raster channels equal.
    scene.look.colour = RingColour::Grey;
    let grey = render_ring(&scene, 4).unwrap();
    let p = at(&grey.image, 700, 200);
    assert!(p[0] == p[1] && p[1] == p[2], "{p:?}");
}

#[test]
fn a_wider_pipe_beyond_a_joint_hides_the_wall_just_past_its_step() {
    // The ring falls just past a step outward: the step's edge hides the nearest wall.
    let mut scene = RingScene::standard();
    scene.pipe.joints = vec![Joint {
        position: 279.0,
        gap: 0.0,
        gap_depth: 0.0,
        step: 6.0,
    }];
    let truth = scene.truth().unwrap();
    for p in truth.points() {
        assert_eq!(p.visibility, Visibility::Shadowed, "{p:?}");
        assert!((p.radius - 156.0).abs() < 1e-9, "{p:?}");
    }
    // Far enough past the step, the wall is seen again: the camera at the axis sees a wall
    // of radius 156 at axial z over the edge (150 at 279) when 156 / z < 150 / 279.
    scene.pipe.joints[0].position = 260.0;
    let truth = scene.truth().unwrap();
    assert!(truth.points().iter().all(RingPoint::is_visible));
}

#[test]
fn a_reflection_is_a_dimmer_blurred_copy_over_its_sector_and_leaves_the_truth_alone() {
    let mut scene = clean(RingScene::standard(), 1.5);
    scene.look.brightness_ratio = 1.0;
    let plain = render_ring(&scene, 1).unwrap();
    let reflection = Reflection {
        scale: 0.85,
        gain: 0.4,
        sigma_px: 3.0,
        sector: Some(Sector {
            start_deg: 0.0,
            end_deg: 180.0,
        }),
    };
    scene.reflections = vec![reflection];
    let frame = render_ring(&scene, 1).unwrap();
    assert_eq!(frame.truth.points(), plain.truth.points());
    let principal = [scene.camera.cx, scene.camera.cy];
    let copy = |a: f64| reflection.image_of(frame.truth.point_at(a).uv.unwrap(), principal);
    let full = scene.look.full_scale();
    for azimuth in [30.0, 90.0, 150.0] {
        // Centred on the scaled curve, at the gain's share of the ring's peak.
        let offset = ridge_offset_of(&frame.image, copy, 3.0, azimuth);
        assert!(offset.abs() < 0.02, "azimuth {azimuth}: offset {offset}");
        let [u, v] = copy(azimuth);
        let peak = bilinear(&frame.image, u, v) / full;
        let expected = reflection.gain * scene.look.amplitude(azimuth);
        assert!((peak / expected - 1.0).abs() < 0.05, "{peak} vs {expected}");
    }
    // Outside the sector: no copy.
    for azimuth in [220.0, 270.0, 320.0] {
        let [u, v] = copy(azimuth);
        assert_eq!(bilinear(&frame.image, u, v), 0.0, "azimuth {azimuth}");
    }
    let bad = RingScene {
        reflections: vec![Reflection {
            gain: 1.5,
            ..reflection
        }],
        ..RingScene::standard()
    };
    let err = bad.validate().unwrap_err().to_string();
    assert!(
        err.contains("reflection gain = 1.5: expected 0..=1"),
        "{err}"
    );
}

#[test]
fn a_cable_over_the_ring_hides_it_in_the_truth_and_in_the_image() {
    let mut scene = clean(RingScene::standard(), 1.5);
    // A dark cable crossing the ring's right side twice, and a bright one its upper left.
    let dark = Cable {
        path: [[560.0, 40.0], [700.0, 250.0], [820.0, 560.0]],
        width_px: 14.0,
        level: 0.0,
        laser_offset_px: None,
    };
    let bright = Cable {
        path: [[100.0, 400.0], [260.0, 200.0], [450.0, 30.0]],
        width_px: 10.0,
        level: 0.7,
        laser_offset_px: None,
    };
    scene.cables = vec![dark, bright];
    let frame = render_ring(&scene, 4).unwrap();
    let truth = &frame.truth;
    let centre = (scene.camera.cx, scene.camera.cy);
    let mut covered = [0, 0];
    for p in truth.points() {
        let [u, v] = p.uv.unwrap();
        let under: Vec<bool> = [dark, bright].iter().map(|c| c.covers(u, v)).collect();
        assert_eq!(
            p.visibility == Visibility::Covered,
            under[0] || under[1],
            "{p:?}"
        );
        for (count, under) in covered.iter_mut().zip(&under) {
            *count += usize::from(*under);
        }
        // The image ray through the point, away from the bands' edges (where the crossing's
        // bisection may land on either side).
        let edge = [(dark, 7.0), (bright, 5.0)]
            .iter()
            .map(|(c, half)| (Cable::distance(&c.polyline(), u, v) - half).abs())
            .fold(f64::INFINITY, f64::min);
        let angle = (centre.1 - v).atan2(u - centre.0).to_degrees();
        let crossing = truth.ray_intersection(centre, angle);
        if edge > 0.1 {
            assert_eq!(crossing.is_some(), p.is_visible(), "{p:?}: {crossing:?}");
        }
        // Well inside a band the cable's own level, never the ring's light.
        let full = scene.look.full_scale();
        if Cable::distance(&dark.polyline(), u, v) < 6.0 {
            let value = frame
                .image
                .pixel(u.round() as usize, v.round() as usize)
                .unwrap();
            assert_eq!(value, [0.0; 3], "{p:?}");
        }
        if Cable::distance(&bright.polyline(), u, v) < 1.0 {
            let value = bilinear(&frame.image, u, v) / full;
            assert!((value - 0.7).abs() < 0.02, "{p:?}: {value}");
        }
    }
    // Each cable hides two stretches of the ring, some 4 to 20 degrees in all.
    println!("ring points under the cables: {covered:?}");
    for count in covered {
        assert!((12..=60).contains(&count), "{covered:?}");
    }
    // The dark cable in the laser's plane: the ring shows on it 6 px toward the principal
    // point; the truth (the wall's ring) is unchanged.
    let mut in_plane = scene.clone();
    in_plane.cables[0].laser_offset_px = Some(6.0);
    let lit = render_ring(&in_plane, 4).unwrap();
    assert_eq!(lit.truth.points(), truth.points());
    let line = dark.polyline();
    let mut arc = 0;
    for p in truth.points() {
        let [u, v] = p.uv.unwrap();
        let (du, dv) = (u - centre.0, v - centre.1);
        let norm = du.hypot(dv);
        let (qu, qv) = (u - 6.0 * du / norm, v - 6.0 * dv / norm);
        // Well inside the band, and beyond the bright cable.
        if Cable::distance(&line, qu, qv) > 4.0 || bright.covers(qu, qv) {
            continue;
        }
        arc += 1;
        let on_cable = bilinear(&lit.image, qu, qv) / scene.look.full_scale();
        let amplitude = scene.look.amplitude(p.azimuth_deg);
        assert!(
            on_cable > 0.5 * amplitude,
            "{p:?}: {on_cable} of {amplitude}"
        );
        assert_eq!(bilinear(&frame.image, qu, qv), 0.0, "{p:?}");
    }
    assert!(
        arc >= 8,
        "{arc} ring points fall well inside the cable when displaced"
    );
    let bad = RingScene {
        cables: vec![Cable {
            width_px: 0.0,
            ..dark
        }],
        ..RingScene::standard()
    };
    let err = bad.validate().unwrap_err().to_string();
    assert!(
        err.contains("cable width_px = 0: expected 0.5..=10000"),
        "{err}"
    );
}
