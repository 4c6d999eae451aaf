//! `laserprof-sim rings`: ring-laser frames in a pipe of known shape, with their truth.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use laserprof_sim::rings::{
    Cable, Dent, Highlight, Joint, Pipe, Reflection, RingColour, RingLaser, RingScene, Sector,
    TRUTH_CSV_HEADER, encode_ring_png, render_laser_off, render_ring,
};

/// Ring-laser frames in a pipe of known shape, with their truth.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example: a 20-frame scan of an oval, offset pipe with a joint, a dent and the mount hiding 250-290 deg:\n  \
laserprof-sim rings --out scan --frames 20 --speed 200 --fps 25 --semi-axes 155,140 --oval-deg 20 \\\n    \
--offset 6,-4 --yaw-deg 1.5 --joint 400:6:3:2 --dent 450:60:12:15:20 --occlude 250:290 --noise 1.5\n\n\
Frames ring_NNNN.png (and ring_NNNN_off.png with --laser-off); truth.csv, one row per frame and\n\
laser azimuth: frame,azimuth_deg,visible,x,y,z,u,v,radius (camera frame, the scene's unit;\n\
empty where the laser misses the wall); frames.csv: frame,distance (the camera's axial\n\
position, start + frame * speed / fps); scene.json: frame 0's scene. Angles are\n\
counter-clockwise as seen, 0 = right, 90 = up; pixel (0, 0) is the top-left pixel's centre."
)]
pub struct Args {
    /// Output directory (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "960x720")]
    pub size: crate::values::Size,
    /// Focal lengths FX,FY in pixels.
    #[arg(long, default_value = "520,520")]
    pub focal: String,
    /// Principal point CX,CY in pixels (default the image centre).
    #[arg(long)]
    pub principal: Option<String>,
    /// OpenCV distortion K1,K2,P1,P2,K3.
    #[arg(long, default_value = "-0.08,0.01,0,0,0")]
    pub distortion: String,
    /// Pipe semi-axes A,B (scene units); equal for a circular pipe.
    #[arg(long, default_value = "150,150")]
    pub semi_axes: String,
    /// Angle of the first semi-axis, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub oval_deg: f64,
    /// Where the pipe axis crosses the camera's z = 0 plane, X,Y (camera frame).
    #[arg(long, default_value = "0,0", allow_hyphen_values = true)]
    pub offset: String,
    /// Pipe axis rotation about the camera's y, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub yaw_deg: f64,
    /// Pipe axis rotation about the camera's x, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub pitch_deg: f64,
    /// Laser plane perpendicular to the optical axis at this distance ahead.
    #[arg(long, default_value_t = 280.0)]
    pub laser_distance: f64,
    /// A laser cone from the camera centre about the optical axis at this half-angle
    /// (degrees) instead of the plane.
    #[arg(long)]
    pub cone_deg: Option<f64>,
    /// A joint POSITION:GAP:GAP_DEPTH:STEP (repeatable).
    #[arg(long, allow_hyphen_values = true)]
    pub joint: Vec<String>,
    /// A dent POSITION:ANGLE_DEG:DEPTH:AXIAL_SIGMA:ANGULAR_SIGMA_DEG (repeatable).
    #[arg(long, allow_hyphen_values = true)]
    pub dent: Vec<String>,
    /// A hidden sector START_DEG:END_DEG of laser azimuth (repeatable).
    #[arg(long, allow_hyphen_values = true)]
    pub occlude: Vec<String>,
    /// A reflection of the ring SCALE:GAIN:SIGMA_PX[:START_DEG:END_DEG] (repeatable): a copy
    /// scaled about the principal point (below 1 inside the ring), GAIN times as bright (at
    /// most 1), of cross-section SIGMA_PX, over the laser azimuths START..END (all by default).
    #[arg(long, allow_hyphen_values = true)]
    pub reflection: Vec<String>,
    /// A cable in view U0:V0:UC:VC:U1:V1:WIDTH_PX:LEVEL[:OFFSET_PX] (repeatable): a band from
    /// (U0, V0) bent toward (UC, VC) to (U1, V1), image px, at LEVEL of full scale (0 black); it
    /// hides the ring where it crosses it (visible 0 in truth.csv). With OFFSET_PX the cable
    /// crosses the laser's plane: the ring shows on it too, OFFSET_PX toward the image's
    /// principal point (negative: away).
    #[arg(long, allow_hyphen_values = true)]
    pub cable: Vec<String>,
    /// A specular highlight AZIMUTH_DEG:SIGMA_DEG:GAIN (repeatable).
    #[arg(long, allow_hyphen_values = true)]
    pub highlight: Vec<String>,
    /// Ring cross-section sigma, px.
    #[arg(long, default_value_t = 1.5)]
    pub sigma_px: f64,
    /// Ring peak at its brightest, fraction of full scale.
    #[arg(long, default_value_t = 0.8)]
    pub peak: f64,
    /// Brightest over dimmest ring brightness.
    #[arg(long, default_value_t = 4.0)]
    pub brightness_ratio: f64,
    /// Dark background level, fraction of full scale.
    #[arg(long, default_value_t = 0.03)]
    pub background: f64,
    /// The robot's lights: lit-wall level at the image corners, fraction of full scale.
    #[arg(long, default_value_t = 0.0)]
    pub wall_light: f64,
    /// Bright sensor columns at each side edge.
    #[arg(long, default_value_t = 0, value_parser = laserprof_cli::args::usize_in(0..=1000))]
    pub edge_columns: usize,
    /// Level the edge columns add, fraction of full scale.
    #[arg(long, default_value_t = 0.3)]
    pub edge_level: f64,
    /// Read noise sigma in counts of the bit depth's full scale.
    #[arg(long, default_value_t = 1.3, value_parser = laserprof_cli::args::non_negative)]
    pub noise: f64,
    /// Bits per sample: 8 or 16.
    #[arg(long, default_value_t = 8)]
    pub bit_depth: u8,
    /// One grey channel instead of RGB with a red laser.
    #[arg(long)]
    pub grey: bool,
    /// Laser azimuths per frame in truth.csv.
    #[arg(long, default_value_t = 360, value_parser = laserprof_cli::args::usize_in(1..=100_000))]
    pub azimuths: usize,
    /// Frames of the scan.
    #[arg(long, default_value_t = 1, value_parser = laserprof_cli::args::usize_in(1..=100_000))]
    pub frames: usize,
    /// The robot's speed along the pipe, scene units per second.
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    pub speed: f64,
    /// Frames per second.
    #[arg(long, default_value_t = 25.0, value_parser = laserprof_cli::args::positive)]
    pub fps: f64,
    /// The camera's axial position at frame 0.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub start: f64,
    /// Also write each frame's laser-off twin.
    #[arg(long)]
    pub laser_off: bool,
    /// Seed of the noise.
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
}

/// `N` numbers separated by `separator`, or an error naming the flag and the form.
fn numbers<const N: usize>(
    flag: &str,
    text: &str,
    separator: char,
    form: &str,
) -> anyhow::Result<[f64; N]> {
    let values: Vec<f64> = text
        .split(separator)
        .map(|t| t.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .with_context(|| format!("--{flag} '{text}': expected {form}"))?;
    values
        .try_into()
        .map_err(|_| anyhow::anyhow!("--{flag} '{text}': expected {form}"))
}

impl Args {
    fn scene(&self) -> anyhow::Result<RingScene> {
        let mut scene = RingScene::standard();
        let k = &mut scene.camera;
        k.width = u32::try_from(self.size.width)?;
        k.height = u32::try_from(self.size.height)?;
        [k.fx, k.fy] = numbers("focal", &self.focal, ',', "FX,FY")?;
        [k.cx, k.cy] = match &self.principal {
            Some(text) => numbers("principal", text, ',', "CX,CY")?,
            None => [
                (self.size.width as f64 - 1.0) / 2.0,
                (self.size.height as f64 - 1.0) / 2.0,
            ],
        };
        let d = &mut k.distortion;
        [d.k1, d.k2, d.p1, d.p2, d.k3] =
            numbers("distortion", &self.distortion, ',', "K1,K2,P1,P2,K3")?;
        scene.pipe = Pipe {
            semi_axes: numbers("semi-axes", &self.semi_axes, ',', "A,B")?,
            orientation_deg: self.oval_deg,
            joints: self
                .joint
                .iter()
                .map(|t| {
                    let [position, gap, gap_depth, step] =
                        numbers("joint", t, ':', "POSITION:GAP:GAP_DEPTH:STEP")?;
                    Ok(Joint {
                        position,
                        gap,
                        gap_depth,
                        step,
                    })
                })
                .collect::<anyhow::Result<_>>()?,
            dents: self
                .dent
                .iter()
                .map(|t| {
                    let [position, angle_deg, depth, axial_sigma, angular_sigma_deg] = numbers(
                        "dent",
                        t,
                        ':',
                        "POSITION:ANGLE_DEG:DEPTH:AXIAL_SIGMA:ANGULAR_SIGMA_DEG",
                    )?;
                    Ok(Dent {
                        position,
                        angle_deg,
                        depth,
                        axial_sigma,
                        angular_sigma_deg,
                    })
                })
                .collect::<anyhow::Result<_>>()?,
        };
        let [offset_x, offset_y] = numbers("offset", &self.offset, ',', "X,Y")?;
        scene.placement.offset_x = offset_x;
        scene.placement.offset_y = offset_y;
        scene.placement.yaw_deg = self.yaw_deg;
        scene.placement.pitch_deg = self.pitch_deg;
        scene.laser = match self.cone_deg {
            Some(half_angle_deg) => RingLaser::cone_ahead(half_angle_deg),
            None => RingLaser::plane_ahead(self.laser_distance),
        };
        scene.occlusions = self
            .occlude
            .iter()
            .map(|t| {
                let [start_deg, end_deg] = numbers("occlude", t, ':', "START_DEG:END_DEG")?;
                Ok(Sector { start_deg, end_deg })
            })
            .collect::<anyhow::Result<_>>()?;
        scene.reflections = self
            .reflection
            .iter()
            .map(|t| {
                let form = "SCALE:GAIN:SIGMA_PX or SCALE:GAIN:SIGMA_PX:START_DEG:END_DEG";
                let (values, sector) = match numbers::<5>("reflection", t, ':', form) {
                    Ok([scale, gain, sigma_px, start_deg, end_deg]) => {
                        ([scale, gain, sigma_px], Some(Sector { start_deg, end_deg }))
                    }
                    Err(_) => (numbers::<3>("reflection", t, ':', form)?, None),
                };
                let [scale, gain, sigma_px] = values;
                Ok(Reflection {
                    scale,
                    gain,
                    sigma_px,
                    sector,
                })
            })
            .collect::<anyhow::Result<_>>()?;
        scene.cables = self
            .cable
            .iter()
            .map(|t| {
                let form = "U0:V0:UC:VC:U1:V1:WIDTH_PX:LEVEL or U0:V0:UC:VC:U1:V1:WIDTH_PX:LEVEL:OFFSET_PX";
                let (values, laser_offset_px) = match numbers::<9>("cable", t, ':', form) {
                    Ok([u0, v0, uc, vc, u1, v1, width_px, level, offset]) => {
                        ([u0, v0, uc, vc, u1, v1, width_px, level], Some(offset))
                    }
                    Err(_) => (numbers::<8>("cable", t, ':', form)?, None),
                };
                let [u0, v0, uc, vc, u1, v1, width_px, level] = values;
                Ok(Cable {
                    path: [[u0, v0], [uc, vc], [u1, v1]],
                    width_px,
                    level,
                    laser_offset_px,
                })
            })
            .collect::<anyhow::Result<_>>()?;
        scene.azimuths = self.azimuths;
        let look = &mut scene.look;
        look.highlights = self
            .highlight
            .iter()
            .map(|t| {
                let [azimuth_deg, sigma_deg, gain] =
                    numbers("highlight", t, ':', "AZIMUTH_DEG:SIGMA_DEG:GAIN")?;
                Ok(Highlight {
                    azimuth_deg,
                    sigma_deg,
                    gain,
                })
            })
            .collect::<anyhow::Result<_>>()?;
        if self.bit_depth != 8 && self.bit_depth != 16 {
            bail!("--bit-depth {}: expected 8 or 16", self.bit_depth);
        }
        look.bit_depth = self.bit_depth;
        look.sigma_px = self.sigma_px;
        look.peak = self.peak;
        look.brightness_ratio = self.brightness_ratio;
        look.background = self.background;
        look.wall_light = self.wall_light;
        look.edge_columns = self.edge_columns;
        look.edge_column_level = if self.edge_columns > 0 {
            self.edge_level
        } else {
            0.0
        };
        look.read_noise = self.noise / look.full_scale();
        look.colour = if self.grey {
            RingColour::Grey
        } else {
            RingColour::Rgb
        };
        scene.validate()?;
        Ok(scene)
    }
}

/// Runs the subcommand.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mut scene = args.scene()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut truth = format!("{TRUTH_CSV_HEADER}\n");
    let mut frames = String::from("frame,distance\n");
    let scene_json = serde_json::to_string_pretty(&serde_json::json!({
        "format": "laserprof/sim-rings",
        "version": 1,
        "scene": scene,
    }))? + "\n";
    let bar = laserprof_cli::progress_bar(args.frames as u64, "ring frames", false);
    let write = |name: String, bytes: &[u8]| {
        let path = args.out.join(name);
        laserprof_cli::write_atomic(&path, bytes)
            .with_context(|| format!("writing {}", path.display()))
    };
    for frame in 0..args.frames {
        let distance = args.start + frame as f64 * args.speed / args.fps;
        scene.placement.travel = distance;
        let seed = args.seed.wrapping_add(2 * frame as u64);
        let rendered = render_ring(&scene, seed).with_context(|| format!("frame {frame}"))?;
        write(
            format!("ring_{frame:04}.png"),
            &encode_ring_png(&rendered.image, &scene.look)?,
        )?;
        if args.laser_off {
            let off = render_laser_off(&scene, seed + 1)?;
            write(
                format!("ring_{frame:04}_off.png"),
                &encode_ring_png(&off, &scene.look)?,
            )?;
        }
        rendered.truth.write_csv_rows(frame, &mut truth);
        frames.push_str(&format!("{frame},{distance}\n"));
        bar.inc(1);
    }
    bar.finish_and_clear();
    write("truth.csv".into(), truth.as_bytes())?;
    write("frames.csv".into(), frames.as_bytes())?;
    write("scene.json".into(), scene_json.as_bytes())?;
    eprintln!(
        "{} ring frames, truth.csv, frames.csv and scene.json in {}",
        args.frames,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
