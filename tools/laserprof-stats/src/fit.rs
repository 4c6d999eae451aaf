//! `laserprof-stats fit`: least squares with the full regression table.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use laserprof_stats::{CsvTable, RegressionTable, fit_linear, fit_polynomial};
use serde::Serialize;

use crate::common::{Format, emit, num, parse_numbers, split_list, to_json};

/// Fit a polynomial in one x column (or a linear model in several) and print the table.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    laserprof-stats fit jig.csv --x pixel --y distance_in --degree 3 --confidence 0.99 \\\n      \
    --predict-at 250,500,750\n  \
    laserprof-stats fit longley.csv --x x1,x2,x3,x4,x5,x6 --y y --format json -o table.json")]
pub struct Args {
    /// CSV file with a header row.
    pub data: PathBuf,
    /// Regressor column(s), comma separated; several columns fit a linear model.
    #[arg(long, value_name = "COL[,COL...]")]
    pub x: String,
    /// Response column.
    #[arg(long, value_name = "COL")]
    pub y: String,
    /// Polynomial degree (one x column only).
    #[arg(long, default_value_t = 1, value_parser = laserprof_cli::args::usize_in(0..=20))]
    pub degree: usize,
    /// Fit without the constant term (R^2 is then uncentred).
    #[arg(long)]
    pub no_intercept: bool,
    /// Confidence level of the intervals and critical values.
    #[arg(long, default_value_t = 0.95, value_parser = laserprof_cli::args::open_unit, allow_negative_numbers = true)]
    pub confidence: f64,
    /// Predict at these x values (comma separated). With several x columns, one point per
    /// flag, its values comma separated in column order; repeat the flag for more points.
    #[arg(long, value_name = "X[,X...]", allow_hyphen_values = true)]
    pub predict_at: Vec<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Write to this file (atomically) instead of stdout.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

#[derive(Serialize)]
struct FitReport<'a> {
    format: &'static str,
    version: u32,
    #[serde(flatten)]
    table: &'a RegressionTable,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let data = CsvTable::read(&args.data)?;
    let xs = split_list(&args.x);
    if xs.is_empty() {
        bail!("--x needs at least one column name");
    }
    let y = data.column(&args.y)?;
    let columns: Vec<Vec<f64>> = xs
        .iter()
        .map(|c| data.column(c))
        .collect::<Result<_, _>>()?;
    let intercept = !args.no_intercept;
    let (fit, points) = if columns.len() == 1 {
        let points = args
            .predict_at
            .iter()
            .map(|s| parse_numbers(s, "--predict-at"))
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .flatten()
            .map(|v| vec![v])
            .collect::<Vec<_>>();
        (
            fit_polynomial(&columns[0], &y, args.degree, intercept),
            points,
        )
    } else {
        if args.degree != 1 {
            bail!("--degree applies to one x column; with several columns the model is linear");
        }
        let named: Vec<(&str, &[f64])> = xs
            .iter()
            .zip(&columns)
            .map(|(n, c)| (n.as_str(), c.as_slice()))
            .collect();
        let points = args
            .predict_at
            .iter()
            .map(|s| {
                let p = parse_numbers(s, "--predict-at")?;
                if p.len() != xs.len() {
                    bail!(
                        "--predict-at '{s}': expected {} values (one per x column {})",
                        xs.len(),
                        xs.join(",")
                    );
                }
                Ok(p)
            })
            .collect::<Result<Vec<_>>>()?;
        (fit_linear(&named, &y, intercept), points)
    };
    let fit = fit.with_context(|| format!("fitting {}", args.data.display()))?;
    let table = fit.table(args.confidence, &points)?;
    let text = match args.format {
        Format::Json => to_json(&FitReport {
            format: "laserprof-stats/fit",
            version: 1,
            table: &table,
        })?,
        Format::Text => render(args, &xs, &table),
    };
    emit(args.output.as_deref(), &text)
}

fn render(args: &Args, xs: &[String], t: &RegressionTable) -> String {
    let mut s = String::new();
    let pct = format!(
        "{}%",
        num(100.0 * t.confidence, 3)
            .trim_end_matches('0')
            .trim_end_matches('.')
    );
    let model = if xs.len() == 1 {
        format!("polynomial of degree {} in {}", args.degree, xs[0])
    } else {
        format!("linear in {}", xs.join(", "))
    };
    let _ = writeln!(
        s,
        "Least squares: {} on {model}, {} intercept ({}, n = {})",
        args.y,
        if t.intercept { "with" } else { "without" },
        args.data.display(),
        t.n
    );
    if t.exact_fit {
        let _ = writeln!(s, "EXACT FIT: every residual is zero; F is infinite.");
    }
    let _ = writeln!(
        s,
        "\n{:<12} {:>14} {:>12} {:>10} {:>10} {:>14} {:>14}",
        "coefficient",
        "estimate",
        "std error",
        "t",
        "p>|t|",
        format!("[{pct} low"),
        "high]"
    );
    for c in &t.coefficients {
        let _ = writeln!(
            s,
            "{:<12} {:>14} {:>12} {:>10} {:>10} {:>14} {:>14}",
            c.name,
            num(c.estimate, 7),
            num(c.std_error, 4),
            num(c.t, 5),
            num(c.p, 3),
            num(c.ci_low, 6),
            num(c.ci_high, 6)
        );
    }
    let rows: [(&str, String); 18] = [
        ("R^2", num(t.r_squared, 8)),
        ("adjusted R^2", num(t.adj_r_squared, 8)),
        (
            "residual SD (standard error of regression)",
            num(t.residual_sd, 6),
        ),
        (
            "seed average error sqrt(SS_res)/n",
            num(t.seed_average_error, 6),
        ),
        ("SS regression", num(t.ss_regression, 8)),
        ("SS residual", num(t.ss_residual, 6)),
        ("SS total", num(t.ss_total, 8)),
        (
            "DOF model / residual",
            format!("{} / {}", t.df_model, t.df_residual),
        ),
        ("F (p)", format!("{} ({})", num(t.f, 7), num(t.f_p, 3))),
        (
            "t_crit / F_crit",
            format!("{} / {}  at {pct}", num(t.t_crit, 5), num(t.f_crit, 5)),
        ),
        ("log-likelihood", num(t.log_likelihood, 7)),
        (
            "AIC / BIC",
            format!("{} / {}", num(t.aic, 7), num(t.bic, 7)),
        ),
        ("LOO (PRESS) RMSE", num(t.loo_rmse, 6)),
        ("condition number of X", num(t.condition_number, 4)),
        ("Durbin-Watson", num(t.durbin_watson, 4)),
        (
            "Jarque-Bera (p)",
            format!("{} ({})", num(t.jarque_bera, 4), num(t.jarque_bera_p, 3)),
        ),
        ("skew", num(t.skew, 4)),
        ("kurtosis", num(t.kurtosis, 4)),
    ];
    let _ = writeln!(s);
    for (name, value) in rows {
        let _ = writeln!(s, "{name:<44} {value}");
    }
    let _ = writeln!(
        s,
        "\n{:>6} {:>14} {:>14} {:>14} {:>12} {:>10} {:>12} {:>10}",
        "obs", "x", "y", "fitted", "residual", "leverage", "studentized", "Cook's D"
    );
    for (i, o) in t.observations.iter().enumerate() {
        let x = o.x.iter().map(|v| num(*v, 6)).collect::<Vec<_>>().join(",");
        let _ = writeln!(
            s,
            "{:>6} {:>14} {:>14} {:>14} {:>12} {:>10} {:>12} {:>10}",
            i + 1,
            x,
            num(o.y, 7),
            num(o.fitted, 7),
            num(o.residual, 4),
            num(o.leverage, 4),
            num(o.studentized, 4),
            num(o.cooks_d, 3)
        );
    }
    if !t.predictions.is_empty() {
        let _ = writeln!(
            s,
            "\n{:>14} {:>14} {:>12} {:>14} {:>14} {:>14} {:>14}",
            "x",
            "mean",
            "mean SE",
            format!("CI {pct} low"),
            "CI high",
            "PI low",
            "PI high"
        );
        for p in &t.predictions {
            let x = p.x.iter().map(|v| num(*v, 6)).collect::<Vec<_>>().join(",");
            let _ = writeln!(
                s,
                "{:>14} {:>14} {:>12} {:>14} {:>14} {:>14} {:>14}",
                x,
                num(p.mean, 7),
                num(p.mean_se, 4),
                num(p.ci_low, 7),
                num(p.ci_high, 7),
                num(p.pi_low, 7),
                num(p.pi_high, 7)
            );
        }
    }
    s
}
