//! Arithmetic expressions over named inputs, parsed from text, evaluated in `f64` or with
//! exact derivatives up to third order (automatic differentiation).
//!
//! Grammar (usual precedence; `^` binds tightest and is right-associative, so `-x^2` is
//! `-(x^2)` and `2^3^2` is `2^9`):
//! `expr = term (('+' | '-') term)*`, `term = unary (('*' | '/') unary)*`,
//! `unary = ('-' | '+') unary | power`, `power = atom ('^' unary)?`,
//! `atom = number | name | name '(' expr (',' expr)? ')' | '(' expr ')'`.
//! Functions: `sqrt exp ln log (= ln) sin cos tan asin acos atan atan2(y, x) abs`; the
//! constant `pi`.
//!
//! A ready crate was considered: `exmex` parses and differentiates symbolically, but its
//! derivative table has no `atan2`, which the pipe geometry needs. So this is a small
//! recursive-descent parser that compiles to a postfix program, and derivatives come from
//! truncated bivariate Taylor
//! polynomials ("jets", forward-mode AD of degree 3 in two seeds `s`, `t`): evaluating with
//! `x_i + s` and `x_j + t` gives `df/dx_i`, `d2f/dx_i dx_j`, `d3f/dx_i dx_j^2` and more in one
//! pass, all exact to rounding.
//!
//! Sizes: sums and products of any length parse, evaluate and print by loops over the
//! postfix program (a stack, no recursion per term); nesting (parentheses, calls, signs,
//! exponents) deeper than [`MAX_NESTING`] is a parse error naming the limit.

use std::fmt;
use std::ops::{Add, Mul, Neg, Sub};

use crate::StatsError;

/// The elementary functions of one argument.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Func {
    Sqrt,
    Exp,
    Ln,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Abs,
}

impl Func {
    fn from_name(name: &str) -> Option<Func> {
        Some(match name {
            "sqrt" => Func::Sqrt,
            "exp" => Func::Exp,
            "ln" | "log" => Func::Ln,
            "sin" => Func::Sin,
            "cos" => Func::Cos,
            "tan" => Func::Tan,
            "asin" => Func::Asin,
            "acos" => Func::Acos,
            "atan" => Func::Atan,
            "abs" => Func::Abs,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Func::Sqrt => "sqrt",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Asin => "asin",
            Func::Acos => "acos",
            Func::Atan => "atan",
            Func::Abs => "abs",
        }
    }

    /// The value and first three derivatives at `a`, or why there are none.
    fn derivatives(self, a: f64) -> Result<[f64; 4], String> {
        let out = match self {
            Func::Sqrt => {
                if a <= 0.0 {
                    return Err(format!(
                        "sqrt({a}) has no derivative (argument must be > 0)"
                    ));
                }
                let v = a.sqrt();
                [v, 0.5 / v, -0.25 / (v * a), 0.375 / (v * a * a)]
            }
            Func::Exp => {
                let v = a.exp();
                [v; 4]
            }
            Func::Ln => {
                if a <= 0.0 {
                    return Err(format!("ln({a}) is undefined (argument must be > 0)"));
                }
                [a.ln(), 1.0 / a, -1.0 / (a * a), 2.0 / (a * a * a)]
            }
            Func::Sin => [a.sin(), a.cos(), -a.sin(), -a.cos()],
            Func::Cos => [a.cos(), -a.sin(), -a.cos(), a.sin()],
            Func::Tan => {
                let t = a.tan();
                let s = 1.0 + t * t;
                [t, s, 2.0 * t * s, s * (2.0 + 6.0 * t * t)]
            }
            Func::Asin | Func::Acos => {
                if a.abs() >= 1.0 {
                    return Err(format!(
                        "{}({a}) has no derivative (argument must lie in (-1, 1))",
                        self.name()
                    ));
                }
                let q = 1.0 - a * a;
                let d1 = 1.0 / q.sqrt();
                let d2 = a / (q * q.sqrt());
                let d3 = (1.0 + 2.0 * a * a) / (q * q * q.sqrt());
                if self == Func::Asin {
                    [a.asin(), d1, d2, d3]
                } else {
                    [a.acos(), -d1, -d2, -d3]
                }
            }
            Func::Atan => {
                let q = 1.0 + a * a;
                [
                    a.atan(),
                    1.0 / q,
                    -2.0 * a / (q * q),
                    (6.0 * a * a - 2.0) / (q * q * q),
                ]
            }
            Func::Abs => {
                if a == 0.0 {
                    return Err("abs(0) has no derivative".into());
                }
                [a.abs(), a.signum(), 0.0, 0.0]
            }
        };
        Ok(out)
    }

    fn apply(self, a: f64) -> f64 {
        match self {
            Func::Sqrt => a.sqrt(),
            Func::Exp => a.exp(),
            Func::Ln => a.ln(),
            Func::Sin => a.sin(),
            Func::Cos => a.cos(),
            Func::Tan => a.tan(),
            Func::Asin => a.asin(),
            Func::Acos => a.acos(),
            Func::Atan => a.atan(),
            Func::Abs => a.abs(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

impl BinOp {
    fn apply(self, l: f64, r: f64) -> f64 {
        match self {
            BinOp::Add => l + r,
            BinOp::Sub => l - r,
            BinOp::Mul => l * r,
            BinOp::Div => l / r,
            BinOp::Pow => l.powf(r),
        }
    }

    fn apply_jet(self, l: Jet, r: &Jet) -> Result<Jet, String> {
        Ok(match self {
            BinOp::Add => l + *r,
            BinOp::Sub => l - *r,
            BinOp::Mul => l * *r,
            BinOp::Div => l * r.recip()?,
            BinOp::Pow => l.pow(r)?,
        })
    }
}

/// One step of an expression compiled to postfix order: operands are pushed on a stack and
/// operators replace the top entries by their result. A flat program rather than a tree, so
/// that evaluating, printing, comparing and dropping a chain of 100,000 terms needs no
/// recursion as deep as the chain. Variables are indices into [`Expression::names`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    Const(f64),
    Var(usize),
    Neg,
    Bin(BinOp),
    Call(Func),
    Atan2,
}

/// How deeply parentheses, function calls, signs and exponents may nest. The parser recurses
/// once per level, so the limit keeps its stack use small on any input; hand-written models
/// nest a few levels.
pub const MAX_NESTING: usize = 256;

/// A parsed expression.
#[derive(Debug, Clone, PartialEq)]
pub struct Expression {
    text: String,
    names: Vec<String>,
    program: Vec<Step>,
    /// The most stack entries `program` holds at once.
    stack_size: usize,
}

impl fmt::Display for Expression {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Num(f64),
    Name(String),
    Op(char),
}

fn parse_error(text: &str, position: usize, message: impl Into<String>) -> StatsError {
    StatsError::Parse {
        expr: text.to_string(),
        position: position + 1,
        message: message.into(),
    }
}

fn tokenize(text: &str) -> Result<Vec<(Token, usize)>, StatsError> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || c == '.' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let s: String = chars[start..i].iter().collect();
            let v: f64 = s
                .parse()
                .map_err(|_| parse_error(text, start, format!("'{s}' is not a number")))?;
            out.push((Token::Num(v), start));
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push((Token::Name(chars[start..i].iter().collect()), start));
        } else if "+-*/^(),".contains(c) {
            out.push((Token::Op(c), i));
            i += 1;
        } else {
            return Err(parse_error(text, i, format!("unexpected character '{c}'")));
        }
    }
    Ok(out)
}

struct Parser<'a> {
    text: &'a str,
    tokens: Vec<(Token, usize)>,
    pos: usize,
    names: Vec<String>,
    program: Vec<Step>,
    /// Levels of [`Parser::unary`] open now; every nesting path passes through it.
    depth: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.pos).map(|t| &t.0)
    }

    fn here(&self) -> usize {
        self.tokens
            .get(self.pos)
            .map_or(self.text.chars().count(), |t| t.1)
    }

    fn eat(&mut self, op: char) -> bool {
        if self.peek() == Some(&Token::Op(op)) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, op: char) -> Result<(), StatsError> {
        if self.eat(op) {
            Ok(())
        } else {
            Err(parse_error(
                self.text,
                self.here(),
                format!("expected '{op}'"),
            ))
        }
    }

    /// A left-associative chain is a loop: each operand is emitted, then its operator.
    fn expr(&mut self) -> Result<(), StatsError> {
        self.term()?;
        loop {
            let op = if self.eat('+') {
                BinOp::Add
            } else if self.eat('-') {
                BinOp::Sub
            } else {
                return Ok(());
            };
            self.term()?;
            self.program.push(Step::Bin(op));
        }
    }

    fn term(&mut self) -> Result<(), StatsError> {
        self.unary()?;
        loop {
            let op = if self.eat('*') {
                BinOp::Mul
            } else if self.eat('/') {
                BinOp::Div
            } else {
                return Ok(());
            };
            self.unary()?;
            self.program.push(Step::Bin(op));
        }
    }

    fn unary(&mut self) -> Result<(), StatsError> {
        if self.depth >= MAX_NESTING {
            return Err(parse_error(
                self.text,
                self.here(),
                format!(
                    "nesting deeper than {MAX_NESTING} levels (each parenthesis, function call, \
                     sign and exponent opens one)"
                ),
            ));
        }
        self.depth += 1;
        let result = if self.eat('-') {
            self.unary().map(|()| self.program.push(Step::Neg))
        } else if self.eat('+') {
            self.unary()
        } else {
            self.power()
        };
        self.depth -= 1;
        result
    }

    fn power(&mut self) -> Result<(), StatsError> {
        self.atom()?;
        if self.eat('^') {
            self.unary()?;
            self.program.push(Step::Bin(BinOp::Pow));
        }
        Ok(())
    }

    fn atom(&mut self) -> Result<(), StatsError> {
        let at = self.here();
        match self.tokens.get(self.pos).map(|t| t.0.clone()) {
            Some(Token::Num(v)) => {
                self.pos += 1;
                self.program.push(Step::Const(v));
            }
            Some(Token::Name(name)) => {
                self.pos += 1;
                if self.eat('(') {
                    let step = if name == "atan2" {
                        Step::Atan2
                    } else if let Some(func) = Func::from_name(&name) {
                        Step::Call(func)
                    } else {
                        return Err(parse_error(
                            self.text,
                            at,
                            format!(
                                "unknown function '{name}' (known: sqrt exp ln log sin cos tan \
                                 asin acos atan atan2 abs)"
                            ),
                        ));
                    };
                    self.expr()?;
                    if step == Step::Atan2 {
                        self.expect(',')?;
                        self.expr()?;
                    }
                    self.expect(')')?;
                    self.program.push(step);
                } else if name == "pi" {
                    self.program.push(Step::Const(std::f64::consts::PI));
                } else {
                    let index = match self.names.iter().position(|n| *n == name) {
                        Some(i) => i,
                        None => {
                            self.names.push(name);
                            self.names.len() - 1
                        }
                    };
                    self.program.push(Step::Var(index));
                }
            }
            Some(Token::Op('(')) => {
                self.pos += 1;
                self.expr()?;
                self.expect(')')?;
            }
            Some(Token::Op(c)) => {
                return Err(parse_error(
                    self.text,
                    at,
                    format!("expected a number, a name or '(', found '{c}'"),
                ));
            }
            None => return Err(parse_error(self.text, at, "unexpected end of expression")),
        }
        Ok(())
    }
}

/// Binding strength of what a printed operand is, for [`Expression::canonical`]: an operand
/// is parenthesised when it binds less tightly than its place in the grammar needs.
const SUM: u8 = 1;
const PRODUCT: u8 = 2;
const UNARY: u8 = 3;
const POWER: u8 = 4;
const ATOM: u8 = 5;

/// A printed operand: its text and how tightly its outermost operator binds.
struct Printed {
    text: String,
    binds: u8,
}

impl Printed {
    fn at_least(self, binds: u8) -> String {
        if self.binds >= binds {
            self.text
        } else {
            format!("({})", self.text)
        }
    }
}

/// A number as text that the tokenizer reads back to the same `f64` (shortest round trip;
/// an exponent for very large or small magnitudes; an overflowing literal for infinity).
fn number_text(v: f64) -> String {
    if v.is_infinite() {
        "1e999".to_string()
    } else if v == 0.0 || (1e-5..1e16).contains(&v) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

impl Expression {
    /// Parses an expression such as `100*(dmax - dmean)/dmean`. Sums and products may have
    /// any number of terms; nesting is limited to [`MAX_NESTING`] levels.
    ///
    /// # Errors
    /// [`StatsError::Parse`] naming the character position and what was expected, or the
    /// nesting limit where it is exceeded.
    pub fn parse(text: &str) -> Result<Expression, StatsError> {
        let mut parser = Parser {
            text,
            tokens: tokenize(text)?,
            pos: 0,
            names: Vec::new(),
            program: Vec::new(),
            depth: 0,
        };
        parser.expr()?;
        if parser.pos < parser.tokens.len() {
            return Err(parse_error(
                text,
                parser.here(),
                "unexpected text after the expression",
            ));
        }
        let mut height = 0usize;
        let mut stack_size = 0usize;
        for step in &parser.program {
            match step {
                Step::Const(_) | Step::Var(_) => height += 1,
                Step::Bin(_) | Step::Atan2 => height -= 1,
                Step::Neg | Step::Call(_) => {}
            }
            stack_size = stack_size.max(height);
        }
        Ok(Expression {
            text: text.to_string(),
            names: parser.names,
            program: parser.program,
            stack_size,
        })
    }

    /// The variable names used, in order of first appearance.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The expression as parsed, with only the parentheses the precedence rules need: shows
    /// how a text was read (`-x^2` stays `-x^2`, `(a*b)+c` becomes `a * b + c`), and parses
    /// back to the same expression (same steps, hence bit-identical values).
    pub fn canonical(&self) -> String {
        let mut stack: Vec<Printed> = Vec::with_capacity(self.stack_size);
        for step in &self.program {
            let printed = match *step {
                Step::Const(c) => Printed {
                    text: number_text(c),
                    binds: ATOM,
                },
                Step::Var(i) => Printed {
                    text: self.names[i].clone(),
                    binds: ATOM,
                },
                Step::Neg => {
                    let Some(a) = stack.pop() else { break };
                    Printed {
                        text: format!("-{}", a.at_least(UNARY)),
                        binds: UNARY,
                    }
                }
                Step::Call(f) => {
                    let Some(a) = stack.pop() else { break };
                    Printed {
                        text: format!("{}({})", f.name(), a.text),
                        binds: ATOM,
                    }
                }
                Step::Atan2 => {
                    let (Some(x), Some(y)) = (stack.pop(), stack.pop()) else {
                        break;
                    };
                    Printed {
                        text: format!("atan2({}, {})", y.text, x.text),
                        binds: ATOM,
                    }
                }
                Step::Bin(op) => {
                    let (Some(r), Some(l)) = (stack.pop(), stack.pop()) else {
                        break;
                    };
                    // Left operands chain without parentheses (left associativity); the
                    // right operand must bind one level tighter, the exponent is a unary.
                    let (binds, sign, left, right) = match op {
                        BinOp::Add => (SUM, " + ", SUM, PRODUCT),
                        BinOp::Sub => (SUM, " - ", SUM, PRODUCT),
                        BinOp::Mul => (PRODUCT, " * ", PRODUCT, UNARY),
                        BinOp::Div => (PRODUCT, " / ", PRODUCT, UNARY),
                        BinOp::Pow => (POWER, "^", ATOM, UNARY),
                    };
                    let mut text = l.at_least(left);
                    text.push_str(sign);
                    text.push_str(&r.at_least(right));
                    Printed { text, binds }
                }
            };
            stack.push(printed);
        }
        stack.pop().map(|p| p.text).unwrap_or_default()
    }

    /// Maps this expression's variables onto positions in `inputs`.
    ///
    /// # Errors
    /// [`StatsError::UnknownName`] for a variable that is not among `inputs`.
    pub(crate) fn bind(&self, inputs: &[String]) -> Result<Vec<usize>, StatsError> {
        self.names
            .iter()
            .map(|name| {
                inputs
                    .iter()
                    .position(|i| i == name)
                    .ok_or_else(|| StatsError::UnknownName {
                        name: name.clone(),
                        expr: self.text.clone(),
                        known: inputs.join(", "),
                    })
            })
            .collect()
    }

    /// Plain `f64` evaluation; `binding` maps variables to positions in `values`. Domain
    /// errors give NaN or infinities (used in Monte Carlo, where they are counted).
    pub(crate) fn eval(&self, binding: &[usize], values: &[f64]) -> f64 {
        let mut stack: Vec<f64> = Vec::with_capacity(self.stack_size);
        for step in &self.program {
            let value = match *step {
                Step::Const(c) => c,
                Step::Var(i) => values[binding[i]],
                Step::Neg => -stack.pop().unwrap_or(f64::NAN),
                Step::Call(f) => f.apply(stack.pop().unwrap_or(f64::NAN)),
                Step::Bin(op) => {
                    let r = stack.pop().unwrap_or(f64::NAN);
                    op.apply(stack.pop().unwrap_or(f64::NAN), r)
                }
                Step::Atan2 => {
                    let x = stack.pop().unwrap_or(f64::NAN);
                    stack.pop().unwrap_or(f64::NAN).atan2(x)
                }
            };
            stack.push(value);
        }
        stack.pop().unwrap_or(f64::NAN)
    }

    /// Evaluation with exact derivatives: variable `k` of `values` gets the jet
    /// `values[k] + s` when `k = seed_s`, `+ t` when `k = seed_t` (`None` for no seed).
    pub(crate) fn eval_jet(
        &self,
        binding: &[usize],
        values: &[f64],
        seed_s: Option<usize>,
        seed_t: Option<usize>,
    ) -> Result<Jet, String> {
        // Every program from `parse` is well formed; this error cannot occur from a parsed text.
        let pop = |stack: &mut Vec<Jet>| stack.pop().ok_or("malformed expression program");
        let mut stack: Vec<Jet> = Vec::with_capacity(self.stack_size);
        for step in &self.program {
            let jet = match *step {
                Step::Const(c) => Jet::constant(c),
                Step::Var(i) => {
                    let k = binding[i];
                    let mut j = Jet::constant(values[k]);
                    if seed_s == Some(k) {
                        j.c[IDX_S] = 1.0;
                    }
                    if seed_t == Some(k) {
                        j.c[IDX_T] = 1.0;
                    }
                    j
                }
                Step::Neg => -pop(&mut stack)?,
                Step::Call(f) => {
                    let a = pop(&mut stack)?;
                    a.compose(f.derivatives(a.value())?)
                }
                Step::Bin(op) => {
                    let r = pop(&mut stack)?;
                    op.apply_jet(pop(&mut stack)?, &r)?
                }
                Step::Atan2 => {
                    let x = pop(&mut stack)?;
                    Jet::atan2(&pop(&mut stack)?, &x)?
                }
            };
            stack.push(jet);
        }
        Ok(pop(&mut stack)?)
    }
}

/// Exponents `(i, j)` of `s^i t^j` of the jet's ten coefficients (total degree <= 3).
const TERMS: [(usize, usize); 10] = [
    (0, 0),
    (1, 0),
    (0, 1),
    (2, 0),
    (1, 1),
    (0, 2),
    (3, 0),
    (2, 1),
    (1, 2),
    (0, 3),
];
const IDX_S: usize = 1;
const IDX_T: usize = 2;

fn term_index(i: usize, j: usize) -> Option<usize> {
    TERMS.iter().position(|&e| e == (i, j))
}

/// A truncated bivariate Taylor polynomial `sum c_ij s^i t^j`, `i + j <= 3`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Jet {
    pub c: [f64; 10],
}

impl Jet {
    fn constant(v: f64) -> Jet {
        let mut c = [0.0; 10];
        c[0] = v;
        Jet { c }
    }

    /// The constant term.
    pub fn value(&self) -> f64 {
        self.c[0]
    }

    /// The coefficient of `s^i t^j` (0 beyond degree 3).
    pub fn coef(&self, i: usize, j: usize) -> f64 {
        term_index(i, j).map_or(0.0, |k| self.c[k])
    }

    fn is_constant(&self) -> bool {
        self.c[1..].iter().all(|&v| v == 0.0)
    }

    fn scale(mut self, k: f64) -> Jet {
        for v in &mut self.c {
            *v *= k;
        }
        self
    }

    /// `f(self)` given `f` and its first three derivatives at `self.value()`.
    fn compose(self, d: [f64; 4]) -> Jet {
        let mut h = self;
        h.c[0] = 0.0;
        let h2 = h * h;
        let h3 = h2 * h;
        let mut out =
            Jet::constant(d[0]) + h.scale(d[1]) + h2.scale(d[2] / 2.0) + h3.scale(d[3] / 6.0);
        out.c[0] = d[0];
        out
    }

    fn recip(self) -> Result<Jet, String> {
        let a = self.value();
        if a == 0.0 {
            return Err("division by zero".into());
        }
        Ok(self.compose([
            1.0 / a,
            -1.0 / (a * a),
            2.0 / (a * a * a),
            -6.0 / (a * a * a * a),
        ]))
    }

    fn pow(self, e: &Jet) -> Result<Jet, String> {
        let a = self.value();
        if e.is_constant() {
            let c = e.value();
            let integer = c.fract() == 0.0;
            if a < 0.0 && !integer {
                return Err(format!(
                    "{a}^{c} is undefined (negative base, fractional power)"
                ));
            }
            if a == 0.0 && c < 3.0 && !(integer && c >= 0.0) {
                return Err(format!("{a}^{c} has no derivative"));
            }
            // Falling factorials c (c-1) ... times a^(c-k); zero past an integer exponent.
            let mut d = [0.0; 4];
            let mut falling = 1.0;
            for (k, dk) in d.iter_mut().enumerate() {
                *dk = if integer && c >= 0.0 && (k as f64) > c {
                    0.0
                } else {
                    falling * a.powf(c - k as f64)
                };
                falling *= c - k as f64;
            }
            return Ok(self.compose(d));
        }
        if a <= 0.0 {
            return Err(format!("{a}^(variable exponent) needs a positive base"));
        }
        let ln = self.compose(Func::Ln.derivatives(a)?);
        let prod = ln * *e;
        Ok(prod.compose(Func::Exp.derivatives(prod.value())?))
    }

    /// `atan2(y, x) = atan2(y0, x0) + atan((x0 y - y0 x) / (x0 x + y0 y))`: the argument of
    /// `atan` has no constant term, so its series is `u - u^3 / 3`.
    fn atan2(y: &Jet, x: &Jet) -> Result<Jet, String> {
        let (y0, x0) = (y.value(), x.value());
        if x0 == 0.0 && y0 == 0.0 {
            return Err("atan2(0, 0) is undefined".into());
        }
        let num = x.scale(y0).scale(-1.0) + y.scale(x0);
        let den = x.scale(x0) + y.scale(y0);
        let mut u = num * den.recip()?;
        u.c[0] = 0.0;
        let mut out = u.compose([0.0, 1.0, 0.0, -2.0]);
        out.c[0] = y0.atan2(x0);
        Ok(out)
    }
}

impl Add for Jet {
    type Output = Jet;
    fn add(mut self, o: Jet) -> Jet {
        for (a, b) in self.c.iter_mut().zip(o.c) {
            *a += b;
        }
        self
    }
}

impl Sub for Jet {
    type Output = Jet;
    fn sub(self, o: Jet) -> Jet {
        self + (-o)
    }
}

impl Neg for Jet {
    type Output = Jet;
    fn neg(self) -> Jet {
        self.scale(-1.0)
    }
}

impl Mul for Jet {
    type Output = Jet;
    fn mul(self, o: Jet) -> Jet {
        let mut c = [0.0; 10];
        for (ka, &(ia, ja)) in TERMS.iter().enumerate() {
            if self.c[ka] == 0.0 {
                continue;
            }
            for (kb, &(ib, jb)) in TERMS.iter().enumerate() {
                if let Some(k) = term_index(ia + ib, ja + jb) {
                    c[k] += self.c[ka] * o.c[kb];
                }
            }
        }
        Jet { c }
    }
}

/// One equation `NAME = EXPR`, split at the first `=`.
///
/// # Errors
/// [`StatsError::Parse`] when there is no `=`, the name is not an identifier, or the
/// expression does not parse.
pub fn parse_equation(text: &str) -> Result<(String, Expression), StatsError> {
    let Some((name, expr)) = text.split_once('=') else {
        return Err(parse_error(text, 0, "expected 'NAME = EXPRESSION'"));
    };
    let name = name.trim();
    let valid = name
        .chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_alphanumeric() || c == '_');
    if !valid {
        return Err(parse_error(
            text,
            0,
            format!("'{name}' is not a valid output name"),
        ));
    }
    let offset = text.find('=').map_or(0, |i| i + 1);
    let expression = Expression::parse(expr).map_err(|e| match e {
        StatsError::Parse {
            position, message, ..
        } => StatsError::Parse {
            expr: text.to_string(),
            position: position + offset,
            message,
        },
        other => other,
    })?;
    Ok((name.to_string(), expression))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn parses_with_precedence_and_evaluates() {
        let e = Expression::parse("-x^2 + 2^3^2 / 4 * y - atan2(y, x) + pi").unwrap();
        assert_eq!(e.names(), ["x", "y"]);
        let (x, y) = (1.5f64, -0.5f64);
        let want = -(x * x) + 512.0 / 4.0 * y - y.atan2(x) + std::f64::consts::PI;
        assert!(close(e.eval(&[0, 1], &[x, y]), want));
        let err = Expression::parse("2 * (x + 1").unwrap_err();
        assert!(
            matches!(err, StatsError::Parse { position: 11, .. }),
            "{err}"
        );
        assert!(Expression::parse("foo(x)").is_err());
        assert!(Expression::parse("x $ y").is_err());
        let (name, e) = parse_equation("q = 100*(dmax - dmean)/dmean").unwrap();
        assert_eq!(name, "q");
        assert_eq!(e.names(), ["dmax", "dmean"]);
        assert!(parse_equation("3q = x").is_err());
    }

    /// Derivatives of every function against closed forms.
    #[test]
    fn jets_give_exact_derivatives() {
        type ClosedForm = fn(f64) -> [f64; 3];
        let cases: [(&str, ClosedForm); 9] = [
            ("sqrt(x)", |x| {
                [0.5 / x.sqrt(), -0.25 * x.powf(-1.5), 0.375 * x.powf(-2.5)]
            }),
            ("exp(2*x)", |x| {
                [
                    2.0 * (2.0 * x).exp(),
                    4.0 * (2.0 * x).exp(),
                    8.0 * (2.0 * x).exp(),
                ]
            }),
            ("ln(x)", |x| [1.0 / x, -1.0 / (x * x), 2.0 / x.powi(3)]),
            ("sin(x)", |x| [x.cos(), -x.sin(), -x.cos()]),
            ("tan(x)", |x| {
                let s = 1.0 / x.cos().powi(2);
                [
                    s,
                    2.0 * s * x.tan(),
                    2.0 * s * s + 4.0 * s * x.tan().powi(2),
                ]
            }),
            ("asin(x/2)", |x| {
                let q = 1.0 - x * x / 4.0;
                [
                    0.5 / q.sqrt(),
                    x / 8.0 / q.powf(1.5),
                    (1.0 + x * x / 2.0) / 8.0 / q.powf(2.5),
                ]
            }),
            ("x^3", |x| [3.0 * x * x, 6.0 * x, 6.0]),
            ("x^x", |x| {
                let l = x.ln() + 1.0;
                let f = x.powf(x);
                [
                    f * l,
                    f * (l * l + 1.0 / x),
                    f * (l.powi(3) + 3.0 * l / x - 1.0 / (x * x)),
                ]
            }),
            ("1/x", |x| {
                [-1.0 / (x * x), 2.0 / x.powi(3), -6.0 / x.powi(4)]
            }),
        ];
        for (text, want) in cases {
            let e = Expression::parse(text).unwrap();
            let x = 0.7;
            let j = e.eval_jet(&[0], &[x], Some(0), None).unwrap();
            let w = want(x);
            assert!(
                close(j.coef(1, 0), w[0]),
                "{text}: {} vs {}",
                j.coef(1, 0),
                w[0]
            );
            assert!(close(2.0 * j.coef(2, 0), w[1]), "{text}: d2");
            assert!(
                close(6.0 * j.coef(3, 0), w[2]),
                "{text}: d3 {} vs {}",
                6.0 * j.coef(3, 0),
                w[2]
            );
        }
    }

    #[test]
    fn mixed_partials_of_atan2_and_products() {
        // f = atan2(y, x): f_x = -y/r2, f_y = x/r2, f_xy = (y^2 - x^2)/r4,
        // f_xyy = 2y(3x^2 - y^2)/r6; the s t^2 coefficient is half of f_xyy.
        let e = Expression::parse("atan2(y, x)").unwrap();
        let (x, y) = (0.8f64, -0.3f64);
        let r2 = x * x + y * y;
        assert_eq!(e.names(), ["y", "x"]);
        let j = e.eval_jet(&[0, 1], &[y, x], Some(1), Some(0)).unwrap();
        assert!(close(j.value(), y.atan2(x)));
        assert!(close(j.coef(1, 0), -y / r2));
        assert!(close(j.coef(0, 1), x / r2));
        assert!(close(j.coef(1, 1), (y * y - x * x) / (r2 * r2)));
        assert!(close(
            2.0 * j.coef(1, 2),
            2.0 * y * (3.0 * x * x - y * y) / r2.powi(3)
        ));
        let e = Expression::parse("x / y").unwrap();
        assert_eq!(
            e.eval_jet(&[0, 1], &[1.0, 0.0], Some(0), None).unwrap_err(),
            "division by zero"
        );
    }

    /// A sum of 100,000 terms: value and derivative by the same loop, no deep recursion.
    #[test]
    fn long_sums_and_products_evaluate_and_differentiate() {
        let n = 100_000;
        let sum = vec!["a"; n].join("+");
        let e = Expression::parse(&sum).unwrap();
        // A quarter: every partial sum is exact, so the value must be too.
        let a = 0.25;
        assert_eq!(e.eval(&[0], &[a]), n as f64 * a);
        let j = e.eval_jet(&[0], &[a], Some(0), None).unwrap();
        assert_eq!(j.value(), n as f64 * a);
        assert_eq!(j.coef(1, 0), n as f64);
        assert_eq!(j.coef(2, 0), 0.0);
        // A product of n factors 1 + 1e-6 and its derivative in the first of two variables.
        let product = format!("a*{}", vec!["b"; n - 1].join("*"));
        let e = Expression::parse(&product).unwrap();
        let (a, b) = (2.0f64, 1.0f64 + 1e-6);
        let want = a * b.powi(n as i32 - 1);
        // n roundings in a row: about n * 2^-53 = 1e-11 relative.
        let got = e.eval(&[0, 1], &[a, b]);
        assert!((got - want).abs() <= 1e-9 * want, "{got} vs {want}");
        let j = e.eval_jet(&[0, 1], &[a, b], Some(1), None).unwrap();
        let d_db = a * (n as f64 - 1.0) * b.powi(n as i32 - 2);
        assert!(
            (j.coef(1, 0) - d_db).abs() <= 1e-9 * d_db,
            "{}",
            j.coef(1, 0)
        );
        // Printing stays flat and reads back to the same program.
        let again = Expression::parse(&e.canonical()).unwrap();
        assert_eq!(again.program, e.program);
    }

    #[test]
    fn nesting_past_the_limit_is_an_error_naming_it() {
        let n = 100_000;
        let deep = format!("{}x{}", "(".repeat(n), ")".repeat(n));
        let err = Expression::parse(&deep).unwrap_err();
        let message = err.to_string();
        assert!(
            message.contains(&format!("deeper than {MAX_NESTING}")),
            "{message}"
        );
        for prefix in ["-", "sqrt(", "2^"] {
            let close_with = if prefix == "sqrt(" { ")" } else { "" };
            let deep = format!("{}x{}", prefix.repeat(n), close_with.repeat(n));
            let err = Expression::parse(&deep).unwrap_err();
            assert!(err.to_string().contains("deeper than"), "{prefix}: {err}");
        }
        // Just inside the limit parses: one level is the outermost operand.
        let depth = MAX_NESTING - 1;
        let inside = format!("{}x{}", "(".repeat(depth), ")".repeat(depth));
        assert_eq!(Expression::parse(&inside).unwrap().eval(&[0], &[1.5]), 1.5);
        let over = format!("({inside})");
        assert!(Expression::parse(&over).is_err());
    }

    #[test]
    fn canonical_text_shows_the_precedence() {
        let cases = [
            ("-x^2 + 2^3^2", "-x^2 + 2^3^2"),
            ("(a*b)+c", "a * b + c"),
            ("a-(b-c)", "a - (b - c)"),
            ("(2^3)^2", "(2^3)^2"),
            ("-(a+b)*c", "-(a + b) * c"),
            ("a/-b", "a / -b"),
            (
                "atan2(y, (x))+pi*ln(1e-300)",
                "atan2(y, x) + 3.141592653589793 * ln(1e-300)",
            ),
        ];
        for (text, want) in cases {
            assert_eq!(Expression::parse(text).unwrap().canonical(), want, "{text}");
        }
    }

    mod properties {
        use super::super::*;
        use proptest::prelude::*;

        /// Random well-formed expression text over the variables `a b c`.
        fn expression_text() -> impl Strategy<Value = String> {
            let leaf = prop_oneof![
                (0.0f64..1e3).prop_map(|v| format!("{v}")),
                prop_oneof![Just("a"), Just("b"), Just("c"), Just("pi"), Just("1e-300")]
                    .prop_map(String::from),
            ];
            leaf.prop_recursive(6, 64, 4, |inner| {
                prop_oneof![
                    (inner.clone(), "[-+*/^]", inner.clone())
                        .prop_map(|(l, op, r)| format!("{l}{op}{r}")),
                    inner.clone().prop_map(|e| format!("({e})")),
                    inner.clone().prop_map(|e| format!("-{e}")),
                    (
                        prop_oneof![Just("sqrt"), Just("exp"), Just("sin"), Just("abs")],
                        inner.clone()
                    )
                        .prop_map(|(f, e)| format!("{f}({e})")),
                    (inner.clone(), inner).prop_map(|(y, x)| format!("atan2({y}, {x})")),
                ]
            })
        }

        fn evaluate(e: &Expression) -> f64 {
            let values: Vec<f64> = (0..e.names().len()).map(|i| 0.5 + i as f64).collect();
            let binding: Vec<usize> = (0..values.len()).collect();
            let _ = e.eval_jet(&binding, &values, Some(0), None);
            e.eval(&binding, &values)
        }

        proptest! {
            /// Any string: a parse or an error, never a panic; what parses evaluates.
            #[test]
            fn random_text_parses_or_errors(text in "[-+*/^(),. 0-9a-ce_πx]{0,40}") {
                if let Ok(e) = Expression::parse(&text) {
                    evaluate(&e);
                    Expression::parse(&e.canonical()).unwrap();
                }
            }

            /// Valid expressions with one character deleted, replaced or inserted.
            #[test]
            fn mutated_expressions_parse_or_error(
                text in expression_text(),
                at in any::<prop::sample::Index>(),
                insert in "[-+*/^(),.0-9a-z]",
                kind in 0..3u8,
            ) {
                let mut chars: Vec<char> = text.chars().collect();
                let i = at.index(chars.len() + 1);
                let c = insert.chars().next().unwrap_or('x');
                match kind {
                    0 if i < chars.len() => { chars.remove(i); }
                    1 if i < chars.len() => chars[i] = c,
                    _ => chars.insert(i, c),
                }
                let mutated: String = chars.into_iter().collect();
                if let Ok(e) = Expression::parse(&mutated) {
                    evaluate(&e);
                }
            }

            /// Printing and parsing again gives the same program, so the same value to the bit.
            #[test]
            fn canonical_text_parses_back_to_the_same_value(text in expression_text()) {
                let e = Expression::parse(&text).unwrap();
                let again = Expression::parse(&e.canonical()).unwrap();
                prop_assert_eq!(&again.program, &e.program);
                prop_assert_eq!(again.names(), e.names());
                let (v, w) = (evaluate(&e), evaluate(&again));
                prop_assert!(v.to_bits() == w.to_bits(), "{} vs {}", v, w);
            }
        }
    }
}
