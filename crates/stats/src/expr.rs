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
//! recursive-descent parser, and derivatives come from truncated bivariate Taylor
//! polynomials ("jets", forward-mode AD of degree 3 in two seeds `s`, `t`): evaluating with
//! `x_i + s` and `x_j + t` gives `df/dx_i`, `d2f/dx_i dx_j`, `d3f/dx_i dx_j^2` and more in one
//! pass, all exact to rounding.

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

/// A parsed expression tree; variables are indices into [`Expression::names`].
#[derive(Debug, Clone, PartialEq)]
enum Node {
    Const(f64),
    Var(usize),
    Neg(Box<Node>),
    Bin(BinOp, Box<Node>, Box<Node>),
    Call(Func, Box<Node>),
    Atan2(Box<Node>, Box<Node>),
}

/// A parsed expression.
#[derive(Debug, Clone, PartialEq)]
pub struct Expression {
    text: String,
    names: Vec<String>,
    root: Node,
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

    fn expr(&mut self) -> Result<Node, StatsError> {
        let mut left = self.term()?;
        loop {
            let op = if self.eat('+') {
                BinOp::Add
            } else if self.eat('-') {
                BinOp::Sub
            } else {
                return Ok(left);
            };
            left = Node::Bin(op, Box::new(left), Box::new(self.term()?));
        }
    }

    fn term(&mut self) -> Result<Node, StatsError> {
        let mut left = self.unary()?;
        loop {
            let op = if self.eat('*') {
                BinOp::Mul
            } else if self.eat('/') {
                BinOp::Div
            } else {
                return Ok(left);
            };
            left = Node::Bin(op, Box::new(left), Box::new(self.unary()?));
        }
    }

    fn unary(&mut self) -> Result<Node, StatsError> {
        if self.eat('-') {
            Ok(Node::Neg(Box::new(self.unary()?)))
        } else if self.eat('+') {
            self.unary()
        } else {
            self.power()
        }
    }

    fn power(&mut self) -> Result<Node, StatsError> {
        let base = self.atom()?;
        if self.eat('^') {
            Ok(Node::Bin(
                BinOp::Pow,
                Box::new(base),
                Box::new(self.unary()?),
            ))
        } else {
            Ok(base)
        }
    }

    fn atom(&mut self) -> Result<Node, StatsError> {
        let at = self.here();
        match self.tokens.get(self.pos).map(|t| t.0.clone()) {
            Some(Token::Num(v)) => {
                self.pos += 1;
                Ok(Node::Const(v))
            }
            Some(Token::Name(name)) => {
                self.pos += 1;
                if self.eat('(') {
                    let first = self.expr()?;
                    let node = if name == "atan2" {
                        self.expect(',')?;
                        let second = self.expr()?;
                        Node::Atan2(Box::new(first), Box::new(second))
                    } else if let Some(func) = Func::from_name(&name) {
                        Node::Call(func, Box::new(first))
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
                    self.expect(')')?;
                    Ok(node)
                } else if name == "pi" {
                    Ok(Node::Const(std::f64::consts::PI))
                } else {
                    let index = match self.names.iter().position(|n| *n == name) {
                        Some(i) => i,
                        None => {
                            self.names.push(name);
                            self.names.len() - 1
                        }
                    };
                    Ok(Node::Var(index))
                }
            }
            Some(Token::Op('(')) => {
                self.pos += 1;
                let inner = self.expr()?;
                self.expect(')')?;
                Ok(inner)
            }
            Some(Token::Op(c)) => Err(parse_error(
                self.text,
                at,
                format!("expected a number, a name or '(', found '{c}'"),
            )),
            None => Err(parse_error(self.text, at, "unexpected end of expression")),
        }
    }
}

impl Expression {
    /// Parses an expression such as `100*(dmax - dmean)/dmean`.
    ///
    /// # Errors
    /// [`StatsError::Parse`] naming the character position and what was expected.
    pub fn parse(text: &str) -> Result<Expression, StatsError> {
        let mut parser = Parser {
            text,
            tokens: tokenize(text)?,
            pos: 0,
            names: Vec::new(),
        };
        let root = parser.expr()?;
        if parser.pos < parser.tokens.len() {
            return Err(parse_error(
                text,
                parser.here(),
                "unexpected text after the expression",
            ));
        }
        Ok(Expression {
            text: text.to_string(),
            names: parser.names,
            root,
        })
    }

    /// The variable names used, in order of first appearance.
    pub fn names(&self) -> &[String] {
        &self.names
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
        fn go(n: &Node, b: &[usize], v: &[f64]) -> f64 {
            match n {
                Node::Const(c) => *c,
                Node::Var(i) => v[b[*i]],
                Node::Neg(a) => -go(a, b, v),
                Node::Bin(op, l, r) => {
                    let (l, r) = (go(l, b, v), go(r, b, v));
                    match op {
                        BinOp::Add => l + r,
                        BinOp::Sub => l - r,
                        BinOp::Mul => l * r,
                        BinOp::Div => l / r,
                        BinOp::Pow => l.powf(r),
                    }
                }
                Node::Call(f, a) => f.apply(go(a, b, v)),
                Node::Atan2(y, x) => go(y, b, v).atan2(go(x, b, v)),
            }
        }
        go(&self.root, binding, values)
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
        fn go(
            n: &Node,
            b: &[usize],
            v: &[f64],
            s: Option<usize>,
            t: Option<usize>,
        ) -> Result<Jet, String> {
            Ok(match n {
                Node::Const(c) => Jet::constant(*c),
                Node::Var(i) => {
                    let k = b[*i];
                    let mut j = Jet::constant(v[k]);
                    if s == Some(k) {
                        j.c[IDX_S] = 1.0;
                    }
                    if t == Some(k) {
                        j.c[IDX_T] = 1.0;
                    }
                    j
                }
                Node::Neg(a) => -go(a, b, v, s, t)?,
                Node::Bin(op, l, r) => {
                    let (l, r) = (go(l, b, v, s, t)?, go(r, b, v, s, t)?);
                    match op {
                        BinOp::Add => l + r,
                        BinOp::Sub => l - r,
                        BinOp::Mul => l * r,
                        BinOp::Div => l * r.recip()?,
                        BinOp::Pow => l.pow(&r)?,
                    }
                }
                Node::Call(f, a) => {
                    let a = go(a, b, v, s, t)?;
                    a.compose(f.derivatives(a.value())?)
                }
                Node::Atan2(y, x) => Jet::atan2(&go(y, b, v, s, t)?, &go(x, b, v, s, t)?)?,
            })
        }
        go(&self.root, binding, values, seed_s, seed_t)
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
}
