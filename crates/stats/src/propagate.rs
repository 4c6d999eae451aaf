//! Propagation of uncertainty (GUM, JCGM 100:2008) through functions given as text.
//!
//! - Inputs are estimates with standard uncertainties and optional correlations
//!   ([`InputSet::new`], [`InputSet::correlate`]), or sample columns
//!   ([`InputSet::from_samples`], GUM H.2: means, standard uncertainties of the means
//!   `s / sqrt(n)`, sample correlations, `n - 1` degrees of freedom).
//! - First order (GUM 5.1.2 / 5.2.2): `u^2(y) = c^T V c` with exact sensitivities
//!   `c_i = df/dx_i` (automatic differentiation, [`crate::expr`]). Kline-McClintock, the
//!   the dissertation's Eq. 7.9, is the uncorrelated case ([`kline_mcclintock`]).
//! - Several outputs at once, with their covariance and correlation matrices (GUM H.2).
//! - Optional second-order terms (GUM 5.1.2 note, for uncorrelated normal inputs):
//!   `sum_ij [ (d2f/dx_i dx_j)^2 / 2 + df/dx_i d3f/dx_i dx_j^2 ] u_i^2 u_j^2`.
//! - Coverage: effective degrees of freedom by Welch-Satterthwaite (GUM G.4.1) over the
//!   first-order contributions (`n - 1` for inputs from joint samples; see
//!   `effective_dof`), `k = t_{(1+p)/2}(nu_eff)`, expanded `U = k u` (with the second-order
//!   `u` when it was asked for).
//! - Monte Carlo (GUM Supplement 1): inputs drawn from the multivariate normal with the same
//!   means and covariance, a seeded `ChaCha8Rng` per block of draws (so parallel and
//!   sequential runs give identical numbers), the probabilistically symmetric coverage
//!   interval.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Serialize, Serializer};

use crate::StatsError;
use crate::dist;
use crate::expr::{Expression, parse_equation};
use crate::json::{self, JsonNumber};

/// One input quantity: estimate, standard uncertainty and degrees of freedom of `u`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Input {
    /// Name used in the expressions.
    pub name: String,
    /// Estimate.
    #[serde(serialize_with = "json::num")]
    pub value: f64,
    /// Standard uncertainty.
    #[serde(serialize_with = "json::num")]
    pub u: f64,
    /// Degrees of freedom of `u` (infinite when `u` is known exactly, Type B).
    #[serde(serialize_with = "json::num")]
    pub dof: f64,
}

impl Input {
    /// An input with infinite degrees of freedom.
    pub fn new(name: &str, value: f64, u: f64) -> Input {
        Input {
            name: name.to_string(),
            value,
            u,
            dof: f64::INFINITY,
        }
    }
}

/// The inputs of a propagation and their correlation matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct InputSet {
    inputs: Vec<Input>,
    /// Row-major `n x n`, unit diagonal.
    correlation: Vec<f64>,
    /// `n - 1` when every input is the mean of the same `n` joint observations.
    joint_dof: Option<f64>,
}

impl InputSet {
    /// Uncorrelated inputs.
    ///
    /// # Errors
    /// [`StatsError::InvalidArgument`] for a repeated name, a non-finite value or a negative or
    /// non-finite uncertainty.
    pub fn new(inputs: Vec<Input>) -> Result<InputSet, StatsError> {
        for (i, input) in inputs.iter().enumerate() {
            if inputs[..i].iter().any(|o| o.name == input.name) {
                return Err(StatsError::InvalidArgument(format!(
                    "input '{}' is given twice",
                    input.name
                )));
            }
            if !input.value.is_finite() || !input.u.is_finite() || input.u < 0.0 {
                return Err(StatsError::InvalidArgument(format!(
                    "input '{}': value {} and uncertainty {} must be finite, the uncertainty >= 0",
                    input.name, input.value, input.u
                )));
            }
            if input.dof.is_nan() || input.dof <= 0.0 {
                return Err(StatsError::InvalidArgument(format!(
                    "input '{}': degrees of freedom must be positive, got {}",
                    input.name, input.dof
                )));
            }
        }
        let n = inputs.len();
        let mut correlation = vec![0.0; n * n];
        for i in 0..n {
            correlation[i * n + i] = 1.0;
        }
        Ok(InputSet {
            inputs,
            correlation,
            joint_dof: None,
        })
    }

    /// Sets the correlation coefficient of inputs `a` and `b`.
    ///
    /// # Errors
    /// [`StatsError::Correlation`] for an unknown name, `a == b`, or `|r| > 1`.
    pub fn correlate(&mut self, a: &str, b: &str, r: f64) -> Result<(), StatsError> {
        let find = |name: &str| {
            self.inputs
                .iter()
                .position(|i| i.name == name)
                .ok_or_else(|| {
                    StatsError::Correlation(format!(
                        "'{name}' is not an input (inputs: {})",
                        self.names().join(", ")
                    ))
                })
        };
        let (i, j) = (find(a)?, find(b)?);
        if i == j {
            return Err(StatsError::Correlation(format!(
                "a correlation needs two different inputs, got '{a}' twice"
            )));
        }
        if r.is_nan() || r.abs() > 1.0 {
            return Err(StatsError::Correlation(format!(
                "r({a}, {b}) = {r} is not in [-1, 1]"
            )));
        }
        let n = self.inputs.len();
        self.correlation[i * n + j] = r;
        self.correlation[j * n + i] = r;
        Ok(())
    }

    /// Inputs from sample columns (GUM 4.2, H.2): each input's estimate is its column's mean,
    /// its standard uncertainty the standard deviation of the mean `s / sqrt(n)`, with
    /// `n - 1` degrees of freedom, and the correlations are the sample correlations of the
    /// columns (GUM 5.2.3, Eq. 17).
    ///
    /// # Errors
    /// [`StatsError::LengthMismatch`] for columns of different lengths,
    /// [`StatsError::TooFewPoints`] for fewer than 2 rows, [`StatsError::NonFinite`] for NaN.
    pub fn from_samples(columns: &[(&str, &[f64])]) -> Result<InputSet, StatsError> {
        let n = columns.first().map_or(0, |c| c.1.len());
        for (name, col) in columns {
            if col.len() != n {
                return Err(StatsError::LengthMismatch {
                    what: format!("sample column '{name}'"),
                    expected: n,
                    got: col.len(),
                });
            }
            if let Some(index) = col.iter().position(|v| !v.is_finite()) {
                return Err(StatsError::NonFinite {
                    what: format!("sample column '{name}'"),
                    index,
                    value: col[index],
                });
            }
        }
        if n < 2 {
            return Err(StatsError::TooFewPoints {
                what: "inputs from samples".into(),
                needed: 2,
                got: n,
            });
        }
        let nf = n as f64;
        let means: Vec<f64> = columns
            .iter()
            .map(|(_, c)| c.iter().sum::<f64>() / nf)
            .collect();
        let cov = |a: usize, b: usize| {
            columns[a]
                .1
                .iter()
                .zip(columns[b].1)
                .map(|(x, y)| (x - means[a]) * (y - means[b]))
                .sum::<f64>()
                / (nf - 1.0)
        };
        let m = columns.len();
        let sd: Vec<f64> = (0..m).map(|a| cov(a, a).sqrt()).collect();
        let inputs = columns
            .iter()
            .enumerate()
            .map(|(a, (name, _))| Input {
                name: (*name).to_string(),
                value: means[a],
                u: sd[a] / nf.sqrt(),
                dof: nf - 1.0,
            })
            .collect();
        let mut set = InputSet::new(inputs)?;
        set.joint_dof = Some(nf - 1.0);
        for a in 0..m {
            for b in a + 1..m {
                let r = if sd[a] > 0.0 && sd[b] > 0.0 {
                    (cov(a, b) / (sd[a] * sd[b])).clamp(-1.0, 1.0)
                } else {
                    0.0
                };
                set.correlation[a * m + b] = r;
                set.correlation[b * m + a] = r;
            }
        }
        Ok(set)
    }

    /// The inputs, in order.
    pub fn inputs(&self) -> &[Input] {
        &self.inputs
    }

    /// Input names, in order.
    pub fn names(&self) -> Vec<String> {
        self.inputs.iter().map(|i| i.name.clone()).collect()
    }

    /// The correlation matrix, row-major `n x n`.
    pub fn correlation(&self) -> &[f64] {
        &self.correlation
    }

    /// The covariance matrix `r_ij u_i u_j`, row-major `n x n`.
    pub fn covariance(&self) -> Vec<f64> {
        let n = self.inputs.len();
        (0..n * n)
            .map(|k| self.correlation[k] * self.inputs[k / n].u * self.inputs[k % n].u)
            .collect()
    }

    fn is_correlated(&self) -> bool {
        let n = self.inputs.len();
        (0..n * n).any(|k| k / n != k % n && self.correlation[k] != 0.0)
    }
}

/// Lower-triangular `L` with `L L^T = V` for a positive *semi*-definite `V` (row-major): a
/// plain Cholesky that accepts zero pivots, since correlations of +/-1 are legitimate here
/// and `faer`'s `llt` rejects them.
fn semidefinite_cholesky(v: &[f64], n: usize) -> Result<Vec<f64>, StatsError> {
    let mut l = vec![0.0f64; n * n];
    for j in 0..n {
        let d = v[j * n + j] - (0..j).map(|k| l[j * n + k].powi(2)).sum::<f64>();
        let scale = v[j * n + j].abs().max(f64::MIN_POSITIVE);
        if d < -1e-10 * scale {
            return Err(StatsError::Correlation(
                "the correlation matrix is not positive semi-definite (the correlations given \
                 contradict each other)"
                    .into(),
            ));
        }
        let ljj = d.max(0.0).sqrt();
        l[j * n + j] = ljj;
        for i in j + 1..n {
            let s = v[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
            l[i * n + j] = if ljj > 1e-8 * scale.sqrt() {
                s / ljj
            } else {
                0.0
            };
        }
    }
    Ok(l)
}

/// Output equations `NAME = EXPR`, evaluated together.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    outputs: Vec<(String, Expression)>,
}

impl Model {
    /// Parses equations such as `q = 100*(dmax - dmean)/dmean`.
    ///
    /// # Errors
    /// [`StatsError::Parse`] for an equation that does not parse,
    /// [`StatsError::InvalidArgument`] for none or a repeated output name.
    pub fn parse<S: AsRef<str>>(equations: &[S]) -> Result<Model, StatsError> {
        if equations.is_empty() {
            return Err(StatsError::InvalidArgument(
                "no output equation given".into(),
            ));
        }
        let mut outputs: Vec<(String, Expression)> = Vec::new();
        for eq in equations {
            let (name, expr) = parse_equation(eq.as_ref())?;
            if outputs.iter().any(|(n, _)| *n == name) {
                return Err(StatsError::InvalidArgument(format!(
                    "output '{name}' is defined twice"
                )));
            }
            outputs.push((name, expr));
        }
        Ok(Model { outputs })
    }

    /// Output names, in order.
    pub fn names(&self) -> Vec<String> {
        self.outputs.iter().map(|(n, _)| n.clone()).collect()
    }

    /// The names the equations use, in order of first appearance.
    pub fn input_names(&self) -> Vec<String> {
        let mut names: Vec<String> = Vec::new();
        for (_, e) in &self.outputs {
            for n in e.names() {
                if !names.contains(n) {
                    names.push(n.clone());
                }
            }
        }
        names
    }
}

/// What to compute besides the first-order result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropagationOptions {
    /// Add the second-order terms of the GUM 5.1.2 note.
    pub second_order: bool,
    /// Monte Carlo draws (GUM S1), none when `None`.
    pub monte_carlo: Option<usize>,
    /// Seed of the Monte Carlo generator.
    pub seed: u64,
    /// Coverage probability of the expanded uncertainty and the Monte Carlo interval.
    pub coverage: f64,
}

impl Default for PropagationOptions {
    fn default() -> Self {
        PropagationOptions {
            second_order: false,
            monte_carlo: None,
            seed: 1,
            coverage: 0.95,
        }
    }
}

/// One input's share of an output's uncertainty.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Contribution {
    /// Input name.
    pub input: String,
    /// Sensitivity coefficient `c_i = df/dx_i` at the estimates.
    #[serde(serialize_with = "json::num")]
    pub sensitivity: f64,
    /// Signed contribution `c_i u(x_i)` (GUM's `u_i(y)` is its absolute value).
    #[serde(serialize_with = "json::num")]
    pub contribution: f64,
}

/// The Monte Carlo (GUM S1) result for one output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MonteCarlo {
    /// Mean of the draws.
    #[serde(serialize_with = "json::num")]
    pub mean: f64,
    /// Standard deviation of the draws.
    #[serde(serialize_with = "json::num")]
    pub u: f64,
    /// Low end of the probabilistically symmetric coverage interval.
    #[serde(serialize_with = "json::num")]
    pub low: f64,
    /// High end of it.
    #[serde(serialize_with = "json::num")]
    pub high: f64,
    /// Draws used.
    pub draws: usize,
    /// Draws at which the function was not finite (left out).
    pub failed: usize,
}

fn opt_num<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(x) => JsonNumber(*x).serialize(s),
        None => s.serialize_none(),
    }
}

/// One output's estimate and uncertainty.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputEstimate {
    /// Output name.
    pub name: String,
    /// `f` at the input estimates.
    #[serde(serialize_with = "json::num")]
    pub value: f64,
    /// First-order combined standard uncertainty.
    #[serde(serialize_with = "json::num")]
    pub u: f64,
    /// With the second-order terms, when asked for.
    #[serde(serialize_with = "opt_num")]
    pub u_second_order: Option<f64>,
    /// Coverage factor.
    #[serde(serialize_with = "json::num")]
    pub k: f64,
    /// Expanded uncertainty `k u`.
    #[serde(serialize_with = "json::num")]
    pub expanded: f64,
    /// Effective degrees of freedom (Welch-Satterthwaite, or `n - 1` for joint samples).
    #[serde(serialize_with = "json::num")]
    pub dof_eff: f64,
    /// Per input used by this output, in input order.
    pub contributions: Vec<Contribution>,
    /// Monte Carlo check, when asked for.
    pub monte_carlo: Option<MonteCarlo>,
}

fn matrix<S: Serializer>(m: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(
        m.iter()
            .map(|row| row.iter().map(|&x| JsonNumber(x)).collect::<Vec<_>>()),
    )
}

/// The result of [`propagate`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Propagation {
    /// One per equation, in order.
    pub outputs: Vec<OutputEstimate>,
    /// Correlation matrix of the outputs (first order), in output order.
    #[serde(serialize_with = "matrix")]
    pub correlation: Vec<Vec<f64>>,
    /// Covariance matrix of the outputs (first order).
    #[serde(serialize_with = "matrix")]
    pub covariance: Vec<Vec<f64>>,
    /// Coverage probability used.
    #[serde(serialize_with = "json::num")]
    pub coverage: f64,
    /// True when second-order terms were added although inputs are correlated (the GUM
    /// formula assumes uncorrelated inputs).
    pub second_order_ignores_correlation: bool,
}

/// Derivatives of one output at the estimates.
struct Derivatives {
    value: f64,
    gradient: Vec<f64>,
    /// The second-order variance terms, when computed.
    second_order: Option<f64>,
}

fn derivatives(
    name: &str,
    expr: &Expression,
    binding: &[usize],
    inputs: &[Input],
    second_order: bool,
) -> Result<Derivatives, StatsError> {
    let values: Vec<f64> = inputs.iter().map(|i| i.value).collect();
    let eval_error = |message: String| StatsError::Evaluation {
        output: name.to_string(),
        message,
    };
    let n = inputs.len();
    let mut gradient = vec![0.0; n];
    let mut d2 = vec![0.0; n * n]; // d2f/dx_i dx_j
    let mut d3 = vec![0.0; n * n]; // d3f/dx_i dx_j^2
    let mut value = expr
        .eval_jet(binding, &values, None, None)
        .map_err(eval_error)?
        .value();
    let used: Vec<usize> = {
        let mut u = binding.to_vec();
        u.sort_unstable();
        u.dedup();
        u
    };
    for &i in &used {
        let jet = expr
            .eval_jet(binding, &values, Some(i), None)
            .map_err(eval_error)?;
        value = jet.value();
        gradient[i] = jet.coef(1, 0);
        d2[i * n + i] = 2.0 * jet.coef(2, 0);
        d3[i * n + i] = 6.0 * jet.coef(3, 0);
    }
    if !value.is_finite() || gradient.iter().any(|g| !g.is_finite()) {
        return Err(eval_error(format!(
            "the value {value} or a sensitivity is not finite"
        )));
    }
    let second = if second_order {
        for (a, &i) in used.iter().enumerate() {
            for &j in &used[a + 1..] {
                let jet = expr
                    .eval_jet(binding, &values, Some(i), Some(j))
                    .map_err(eval_error)?;
                d2[i * n + j] = jet.coef(1, 1);
                d2[j * n + i] = jet.coef(1, 1);
                d3[i * n + j] = 2.0 * jet.coef(1, 2);
                d3[j * n + i] = 2.0 * jet.coef(2, 1);
            }
        }
        let mut extra = 0.0;
        for i in 0..n {
            for j in 0..n {
                let w = inputs[i].u.powi(2) * inputs[j].u.powi(2);
                extra += (0.5 * d2[i * n + j].powi(2) + gradient[i] * d3[i * n + j]) * w;
            }
        }
        Some(extra)
    } else {
        None
    };
    Ok(Derivatives {
        value,
        gradient,
        second_order: second,
    })
}

/// Draws `count` input vectors from `N(mean, L L^T)` and evaluates every output; blocks of
/// 4096 draws use stream `block` of a `ChaCha8Rng` seeded with `seed`.
fn monte_carlo_block(
    model: &Model,
    bindings: &[Vec<usize>],
    means: &[f64],
    chol: &[f64],
    seed: u64,
    block: u64,
    count: usize,
) -> Vec<Vec<f64>> {
    let n = means.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(block);
    let mut out = vec![Vec::with_capacity(count); model.outputs.len()];
    let mut z = vec![0.0; n];
    let mut x = vec![0.0; n];
    for _ in 0..count {
        for zk in z.iter_mut() {
            *zk = StandardNormal.sample(&mut rng);
        }
        for i in 0..n {
            x[i] = means[i] + (0..=i).map(|k| chol[i * n + k] * z[k]).sum::<f64>();
        }
        for ((_, expr), (o, b)) in model.outputs.iter().zip(out.iter_mut().zip(bindings)) {
            o.push(expr.eval(b, &x));
        }
    }
    out
}

const MC_BLOCK: usize = 4096;

fn summarise_draws(mut draws: Vec<f64>, coverage: f64) -> MonteCarlo {
    let total = draws.len();
    draws.retain(|v| v.is_finite());
    let failed = total - draws.len();
    let m = draws.len();
    if m < 2 {
        return MonteCarlo {
            mean: f64::NAN,
            u: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
            draws: m,
            failed,
        };
    }
    let mean = draws.iter().sum::<f64>() / m as f64;
    let u = (draws.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (m - 1) as f64).sqrt();
    draws.sort_by(f64::total_cmp);
    // GUM S1 7.7.2: q = pM rounded, r = (M - q)/2 rounded; interval [y_(r), y_(r+q)] (1-based).
    let q = ((coverage * m as f64).round() as usize).clamp(1, m);
    let r = (((m - q) as f64) / 2.0).round() as usize;
    let low_index = r.saturating_sub(1).min(m - 1);
    let high_index = (r + q).saturating_sub(1).min(m - 1);
    MonteCarlo {
        mean,
        u,
        low: draws[low_index],
        high: draws[high_index],
        draws: m,
        failed,
    }
}

fn monte_carlo(
    model: &Model,
    bindings: &[Vec<usize>],
    inputs: &InputSet,
    draws: usize,
    seed: u64,
    coverage: f64,
    parallel: bool,
) -> Result<Vec<MonteCarlo>, StatsError> {
    let n = inputs.inputs.len();
    let chol = semidefinite_cholesky(&inputs.covariance(), n)?;
    let means: Vec<f64> = inputs.inputs.iter().map(|i| i.value).collect();
    let blocks: Vec<(u64, usize)> = (0..draws.div_ceil(MC_BLOCK))
        .map(|b| (b as u64, MC_BLOCK.min(draws - b * MC_BLOCK)))
        .collect();
    let run = |&(block, count): &(u64, usize)| {
        monte_carlo_block(model, bindings, &means, &chol, seed, block, count)
    };
    let results: Vec<Vec<Vec<f64>>> = if parallel {
        blocks.par_iter().map(run).collect()
    } else {
        blocks.iter().map(run).collect()
    };
    Ok((0..model.outputs.len())
        .map(|o| {
            let all: Vec<f64> = results.iter().flat_map(|r| r[o].iter().copied()).collect();
            summarise_draws(all, coverage)
        })
        .collect())
}

/// Effective degrees of freedom of an output with first-order uncertainty `u`.
///
/// - Inputs that are means of the same `n` joint observations (GUM H.2): `n - 1`, as when
///   the output is computed per observation and averaged (GUM H.2.4, approach 1).
/// - Uncorrelated inputs: Welch-Satterthwaite (GUM G.4.1), inputs with infinite dof adding
///   nothing.
/// - Correlated inputs otherwise: Welch-Satterthwaite is defined only without correlation and
///   can fall below every input's dof when correlations cancel; the result is then bounded
///   below by the smallest dof of the inputs used.
fn effective_dof(inputs: &InputSet, used: &[usize], gradient: &[f64], u: f64) -> f64 {
    if let Some(dof) = inputs.joint_dof {
        return dof;
    }
    let list = &inputs.inputs;
    let denominator: f64 = used
        .iter()
        .map(|&i| (gradient[i] * list[i].u).powi(4) / list[i].dof)
        .sum();
    let ws = if denominator > 0.0 {
        u.powi(4) / denominator
    } else {
        f64::INFINITY
    };
    if inputs.is_correlated() {
        let smallest = used
            .iter()
            .filter(|&&i| gradient[i] * list[i].u != 0.0)
            .map(|&i| list[i].dof)
            .fold(f64::INFINITY, f64::min);
        ws.max(smallest)
    } else {
        ws
    }
}

/// Propagates the uncertainty of `inputs` through every equation of `model`.
///
/// # Errors
/// [`StatsError::UnknownName`] for a name in an equation that is not an input;
/// [`StatsError::Evaluation`] when an equation cannot be evaluated or differentiated at the
/// estimates (division by zero, `sqrt` of a negative number, ...);
/// [`StatsError::Correlation`] for an inconsistent correlation matrix;
/// [`StatsError::InvalidArgument`] for a coverage outside (0, 1) or zero Monte Carlo draws.
pub fn propagate(
    model: &Model,
    inputs: &InputSet,
    options: &PropagationOptions,
) -> Result<Propagation, StatsError> {
    propagate_impl(model, inputs, options, true)
}

/// [`propagate`] with the Monte Carlo draws made on one thread; identical output.
///
/// # Errors
/// As [`propagate`].
pub fn propagate_sequential(
    model: &Model,
    inputs: &InputSet,
    options: &PropagationOptions,
) -> Result<Propagation, StatsError> {
    propagate_impl(model, inputs, options, false)
}

fn propagate_impl(
    model: &Model,
    inputs: &InputSet,
    options: &PropagationOptions,
    parallel: bool,
) -> Result<Propagation, StatsError> {
    if !(options.coverage > 0.0 && options.coverage < 1.0) {
        return Err(StatsError::InvalidArgument(format!(
            "coverage must lie strictly between 0 and 1, got {}",
            options.coverage
        )));
    }
    if options.monte_carlo == Some(0) {
        return Err(StatsError::InvalidArgument(
            "Monte Carlo needs at least one draw".into(),
        ));
    }
    let names = inputs.names();
    let n = names.len();
    // Validates the correlation matrix even without Monte Carlo.
    semidefinite_cholesky(inputs.correlation(), n)?;
    let bindings: Vec<Vec<usize>> = model
        .outputs
        .iter()
        .map(|(_, e)| e.bind(&names))
        .collect::<Result<_, _>>()?;
    let cov = inputs.covariance();
    let mut derivs = Vec::new();
    for ((name, expr), binding) in model.outputs.iter().zip(&bindings) {
        derivs.push(derivatives(
            name,
            expr,
            binding,
            &inputs.inputs,
            options.second_order,
        )?);
    }
    let m = derivs.len();
    let mut out_cov = vec![vec![0.0; m]; m];
    for a in 0..m {
        for b in a..m {
            let (ga, gb) = (&derivs[a].gradient, &derivs[b].gradient);
            let c: f64 = (0..n)
                .map(|i| (0..n).map(|j| ga[i] * cov[i * n + j] * gb[j]).sum::<f64>())
                .sum();
            out_cov[a][b] = c;
            out_cov[b][a] = c;
        }
    }
    let mc = match options.monte_carlo {
        Some(draws) => Some(monte_carlo(
            model,
            &bindings,
            inputs,
            draws,
            options.seed,
            options.coverage,
            parallel,
        )?),
        None => None,
    };
    let mut outputs = Vec::with_capacity(m);
    for (o, d) in derivs.iter().enumerate() {
        let u = out_cov[o][o].max(0.0).sqrt();
        let u_second_order = d.second_order.map(|extra| (u * u + extra).max(0.0).sqrt());
        let mut used: Vec<usize> = bindings[o].clone();
        used.sort_unstable();
        used.dedup();
        let contributions: Vec<Contribution> = used
            .iter()
            .map(|&i| Contribution {
                input: names[i].clone(),
                sensitivity: d.gradient[i],
                contribution: d.gradient[i] * inputs.inputs[i].u,
            })
            .collect();
        let dof_eff = effective_dof(inputs, &used, &d.gradient, u);
        let k = dist::t_two_sided_critical(options.coverage, dof_eff)?;
        outputs.push(OutputEstimate {
            name: model.outputs[o].0.clone(),
            value: d.value,
            u,
            u_second_order,
            k,
            expanded: k * u_second_order.unwrap_or(u),
            dof_eff,
            contributions,
            monte_carlo: mc.as_ref().map(|v| v[o].clone()),
        });
    }
    let correlation = (0..m)
        .map(|a| {
            (0..m)
                .map(|b| {
                    if a == b {
                        1.0
                    } else {
                        out_cov[a][b] / (outputs[a].u * outputs[b].u)
                    }
                })
                .collect()
        })
        .collect();
    Ok(Propagation {
        outputs,
        correlation,
        covariance: out_cov,
        coverage: options.coverage,
        second_order_ignores_correlation: options.second_order && inputs.is_correlated(),
    })
}

/// Kline-McClintock (the dissertation's Eq. 7.9): the value of `equation` (`NAME = EXPR`) and
/// `sqrt(sum (df/dx_i U_i)^2)` for uncorrelated inputs `(name, value, U)`. The `U` may be
/// standard or expanded uncertainties; the result is of the same kind.
///
/// # Errors
/// As [`propagate`] and [`Model::parse`].
pub fn kline_mcclintock(
    equation: &str,
    inputs: &[(&str, f64, f64)],
) -> Result<(f64, f64), StatsError> {
    let model = Model::parse(&[equation])?;
    let set = InputSet::new(
        inputs
            .iter()
            .map(|&(name, value, u)| Input::new(name, value, u))
            .collect(),
    )?;
    let result = propagate(&model, &set, &PropagationOptions::default())?;
    let out = &result.outputs[0];
    Ok((out.value, out.u))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn seed_ovality_kline_mcclintock() {
        // Seed Eq. 7.9-7.11 with U = 0.001446 in at Dmean = 12.000, Dmax = 12.040:
        // U_q = 0.017070 % (the dissertation's chapter 7).
        let (q, u) = kline_mcclintock(
            "q = 100*(dmax - dmean)/dmean",
            &[("dmax", 12.040, 0.001446), ("dmean", 12.000, 0.001446)],
        )
        .unwrap();
        assert!((q - 1.0 / 3.0).abs() < 1e-12);
        assert!((u - 0.017070).abs() < 5e-7, "{u}");
        // Independently: the partials of Eq. 7.11.
        let closed = ((100.0 / 12.0f64) * 0.001446).hypot(100.0 * 12.04 / 144.0 * 0.001446);
        assert!((u - closed).abs() < 1e-15);
    }

    #[test]
    fn bad_models_are_clear_errors() {
        let set =
            InputSet::new(vec![Input::new("a", 1.0, 0.1), Input::new("b", 0.0, 0.1)]).unwrap();
        let opts = PropagationOptions::default();
        let err = propagate(&Model::parse(&["y = a + c"]).unwrap(), &set, &opts).unwrap_err();
        assert!(
            matches!(&err, StatsError::UnknownName { name, .. } if name == "c"),
            "{err}"
        );
        let err = propagate(&Model::parse(&["y = a / b"]).unwrap(), &set, &opts).unwrap_err();
        assert!(err.to_string().contains("division by zero"), "{err}");
        let err = propagate(&Model::parse(&["y = sqrt(b - a)"]).unwrap(), &set, &opts).unwrap_err();
        assert!(matches!(err, StatsError::Evaluation { .. }), "{err}");
        let mut bad = InputSet::new(vec![
            Input::new("a", 1.0, 0.1),
            Input::new("b", 1.0, 0.1),
            Input::new("c", 1.0, 0.1),
        ])
        .unwrap();
        bad.correlate("a", "b", 0.9).unwrap();
        bad.correlate("a", "c", 0.9).unwrap();
        bad.correlate("b", "c", -0.9).unwrap();
        let err = propagate(&Model::parse(&["y = a + b + c"]).unwrap(), &bad, &opts).unwrap_err();
        assert!(matches!(err, StatsError::Correlation(_)), "{err}");
        assert!(bad.correlate("a", "z", 0.1).is_err());
        assert!(bad.correlate("a", "b", 1.5).is_err());
        assert!(Model::parse(&["y = a", "y = b"]).is_err());
    }

    #[test]
    fn monte_carlo_agrees_with_first_order_on_a_linear_model_and_is_thread_independent() {
        let mut set =
            InputSet::new(vec![Input::new("a", 1.0, 0.1), Input::new("b", 2.0, 0.2)]).unwrap();
        set.correlate("a", "b", 0.5).unwrap();
        let model = Model::parse(&["y = 3*a - b", "z = a + b"]).unwrap();
        let opts = PropagationOptions {
            monte_carlo: Some(50_000),
            seed: 42,
            ..PropagationOptions::default()
        };
        let par = propagate(&model, &set, &opts).unwrap();
        let seq = propagate_sequential(&model, &set, &opts).unwrap();
        assert_eq!(par, seq);
        // u(y)^2 = 9*0.01 + 0.04 - 2*3*0.5*0.1*0.2 = 0.07
        let y = &par.outputs[0];
        assert!((y.u - 0.07f64.sqrt()).abs() < 1e-15);
        let mc = y.monte_carlo.as_ref().unwrap();
        assert!((mc.mean - 1.0).abs() < 0.005, "{mc:?}");
        assert!((mc.u / y.u - 1.0).abs() < 0.02, "{mc:?}");
        assert!((mc.high - mc.low) / (2.0 * 1.959964 * y.u) - 1.0 < 0.03);
        // cov(y, z) = 3*0.01 + 3*0.01 - 0.01 - 0.04 = 0.01
        assert!((par.covariance[0][1] - 0.01).abs() < 1e-15);
        let other_seed = propagate(&model, &set, &PropagationOptions { seed: 43, ..opts }).unwrap();
        assert_ne!(other_seed.outputs[0].monte_carlo, y.monte_carlo);
    }
}
