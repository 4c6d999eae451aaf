//! `laserprof-stats propagate`: GUM uncertainty propagation through text expressions.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use laserprof_stats::{
    CsvTable, Input, InputSet, Model, Propagation, PropagationOptions, propagate,
};
use serde::Serialize;

use crate::common::{Format, emit, num, parse_numbers, to_json};

/// Propagate input uncertainties through one or more expressions (GUM, JCGM 100).
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    laserprof-stats propagate --expr 'q = 100*(dmax - dmean)/dmean' \\\n      \
    --input dmax=12.040,0.001446 --input dmean=12.000,0.001446\n  \
    laserprof-stats propagate --expr 'R = V/I*cos(phi)' --expr 'X = V/I*sin(phi)' \\\n      \
    --samples vi_phi.csv --monte-carlo 200000 --seed 7 --format json\n\n\
    An input is NAME=VALUE,U (standard uncertainty) or NAME=VALUE,U,DOF; --corr A,B=R sets a\n\
    correlation. With --samples every name used is a CSV column: its mean, the standard\n\
    uncertainty of the mean and the sample correlations are used (GUM H.2).")]
pub struct Args {
    /// An output equation `NAME = EXPR`; repeat for several outputs.
    #[arg(long = "expr", value_name = "NAME = EXPR", required = true)]
    pub exprs: Vec<String>,
    /// An input `NAME=VALUE,U[,DOF]`; repeat for each.
    #[arg(
        long = "input",
        value_name = "NAME=VALUE,U",
        conflicts_with = "samples"
    )]
    pub inputs: Vec<String>,
    /// A correlation `A,B=R` between two inputs.
    #[arg(long = "corr", value_name = "A,B=R", conflicts_with = "samples")]
    pub corrs: Vec<String>,
    /// CSV of repeated observations, one column per input.
    #[arg(long, value_name = "FILE.csv")]
    pub samples: Option<PathBuf>,
    /// Add the second-order terms (GUM 5.1.2 note; uncorrelated inputs).
    #[arg(long)]
    pub second_order: bool,
    /// Monte Carlo check with this many draws (GUM Supplement 1).
    #[arg(long, value_name = "N", value_parser = laserprof_cli::args::usize_in(2..=100_000_000))]
    pub monte_carlo: Option<usize>,
    /// Seed of the Monte Carlo generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Coverage probability of the expanded uncertainty.
    #[arg(long, default_value_t = 0.95, value_parser = laserprof_cli::args::open_unit, allow_negative_numbers = true)]
    pub coverage: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Write to this file (atomically) instead of stdout.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

fn parse_input(text: &str) -> Result<Input> {
    let Some((name, rest)) = text.split_once('=') else {
        bail!("--input '{text}': expected NAME=VALUE,U or NAME=VALUE,U,DOF");
    };
    let numbers = parse_numbers(rest, &format!("--input '{text}'"))?;
    let (value, u, dof) = match numbers.as_slice() {
        [v, u] => (*v, *u, f64::INFINITY),
        [v, u, dof] => (*v, *u, *dof),
        _ => bail!("--input '{text}': expected VALUE,U or VALUE,U,DOF after '='"),
    };
    Ok(Input {
        name: name.trim().to_string(),
        value,
        u,
        dof,
    })
}

fn parse_corr(text: &str) -> Result<(String, String, f64)> {
    let parsed = text.split_once('=').and_then(|(pair, r)| {
        let (a, b) = pair.split_once(',')?;
        Some((
            a.trim().to_string(),
            b.trim().to_string(),
            r.trim().parse::<f64>().ok()?,
        ))
    });
    parsed.with_context(|| format!("--corr '{text}': expected A,B=R with R a number"))
}

#[derive(Serialize)]
struct Report<'a> {
    format: &'static str,
    version: u32,
    #[serde(flatten)]
    result: &'a Propagation,
    inputs: &'a [Input],
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let model = Model::parse(&args.exprs)?;
    let inputs = if let Some(path) = &args.samples {
        let data = CsvTable::read(path)?;
        let names = model.input_names();
        let columns: Vec<Vec<f64>> = names
            .iter()
            .map(|n| data.column(n))
            .collect::<Result<_, _>>()?;
        let named: Vec<(&str, &[f64])> = names
            .iter()
            .zip(&columns)
            .map(|(n, c)| (n.as_str(), c.as_slice()))
            .collect();
        InputSet::from_samples(&named).with_context(|| format!("samples in {}", path.display()))?
    } else {
        if args.inputs.is_empty() {
            bail!("give the inputs with --input NAME=VALUE,U (or --samples FILE.csv)");
        }
        let list = args
            .inputs
            .iter()
            .map(|s| parse_input(s))
            .collect::<Result<Vec<_>>>()?;
        let mut set = InputSet::new(list)?;
        for c in &args.corrs {
            let (a, b, r) = parse_corr(c)?;
            set.correlate(&a, &b, r)?;
        }
        set
    };
    let options = PropagationOptions {
        second_order: args.second_order,
        monte_carlo: args.monte_carlo,
        seed: args.seed,
        coverage: args.coverage,
    };
    let result = propagate(&model, &inputs, &options)?;
    let text = match args.format {
        Format::Json => to_json(&Report {
            format: "laserprof-stats/propagate",
            version: 1,
            result: &result,
            inputs: inputs.inputs(),
        })?,
        Format::Text => render(&result, &inputs),
    };
    emit(args.output.as_deref(), &text)
}

fn render(r: &Propagation, inputs: &InputSet) -> String {
    let mut s = String::new();
    let pct = 100.0 * r.coverage;
    let _ = writeln!(
        s,
        "{:<12} {:>16} {:>12} {:>12} {:>12}",
        "input", "value", "u", "dof", ""
    );
    for i in inputs.inputs() {
        let _ = writeln!(
            s,
            "{:<12} {:>16} {:>12} {:>12}",
            i.name,
            num(i.value, 9),
            num(i.u, 5),
            num(i.dof, 4)
        );
    }
    for o in &r.outputs {
        let _ = writeln!(s, "\n{} = {}", o.name, num(o.value, 9));
        let _ = writeln!(s, "  u (first order)          {}", num(o.u, 6));
        if let Some(u2) = o.u_second_order {
            let _ = writeln!(s, "  u (with second order)    {}", num(u2, 6));
        }
        let _ = writeln!(s, "  effective dof            {}", num(o.dof_eff, 4));
        let _ = writeln!(
            s,
            "  expanded U ({pct}%)        {}  (k = {})",
            num(o.expanded, 6),
            num(o.k, 5)
        );
        let _ = writeln!(
            s,
            "  {:<12} {:>14} {:>14} {:>8}",
            "input", "sensitivity", "c*u", "share"
        );
        let total: f64 = o.contributions.iter().map(|c| c.contribution.powi(2)).sum();
        for c in &o.contributions {
            let share = if total > 0.0 {
                100.0 * c.contribution.powi(2) / total
            } else {
                0.0
            };
            let _ = writeln!(
                s,
                "  {:<12} {:>14} {:>14} {:>7.2}%",
                c.input,
                num(c.sensitivity, 6),
                num(c.contribution, 5),
                share
            );
        }
        if let Some(mc) = &o.monte_carlo {
            let _ = writeln!(
                s,
                "  Monte Carlo ({} draws{}): mean {}, u {}, {pct}% interval [{}, {}]",
                mc.draws,
                if mc.failed > 0 {
                    format!(", {} not finite", mc.failed)
                } else {
                    String::new()
                },
                num(mc.mean, 9),
                num(mc.u, 5),
                num(mc.low, 9),
                num(mc.high, 9)
            );
        }
    }
    if r.outputs.len() > 1 {
        let _ = writeln!(s, "\ncorrelation of the outputs");
        let _ = write!(s, "{:<12}", "");
        for o in &r.outputs {
            let _ = write!(s, " {:>10}", o.name);
        }
        let _ = writeln!(s);
        for (o, row) in r.outputs.iter().zip(&r.correlation) {
            let _ = write!(s, "{:<12}", o.name);
            for v in row {
                let _ = write!(s, " {:>10}", num(*v, 4));
            }
            let _ = writeln!(s);
        }
    }
    if r.second_order_ignores_correlation {
        let _ = writeln!(
            s,
            "\nnote: the second-order terms assume uncorrelated inputs"
        );
    }
    s
}
