//! The weighted-sum channels of `--channel`: `r-g`, `r-(g+b)/2`, `1.0*r-0.5*g-0.5*b`.
//!
//! A small recursive-descent parser over linear forms: every sub-expression is a constant plus
//! a weight per colour, so `(g+b)/2` and `0.5*g+0.5*b` are the same channel. A product is
//! allowed only when one side is a number, a quotient only by a non-zero number, and the
//! result must be a pure weighted sum (no constant term, some weight non-zero).

/// Longest expression accepted, in bytes.
const MAX_LEN: usize = 256;
/// Deepest nesting of parentheses and signs accepted (keeps the recursion bounded).
const MAX_DEPTH: usize = 32;
/// Largest weight magnitude accepted: larger ones are typos, and keep sums of 65535-scale
/// samples far from overflow of precision.
pub(crate) const MAX_WEIGHT: f64 = 1e6;

/// What a `--channel` weighted sum may contain, for error messages.
const GRAMMAR: &str = "r, g, b (or red, green, blue), numbers, + - * / and parentheses";

/// A constant plus a weight for red, green and blue.
#[derive(Debug, Clone, Copy)]
struct Linear {
    constant: f64,
    weights: [f64; 3],
}

impl Linear {
    fn constant(value: f64) -> Self {
        Self {
            constant: value,
            weights: [0.0; 3],
        }
    }

    fn is_constant(&self) -> bool {
        self.weights.iter().all(|&w| w == 0.0)
    }

    fn scaled(self, k: f64) -> Self {
        Self {
            constant: self.constant * k,
            weights: self.weights.map(|w| w * k),
        }
    }

    fn plus(self, other: Self, sign: f64) -> Self {
        let mut weights = self.weights;
        for (w, o) in weights.iter_mut().zip(other.weights) {
            *w += sign * o;
        }
        Self {
            constant: self.constant + sign * other.constant,
            weights,
        }
    }
}

struct Parser<'a> {
    text: &'a str,
    pos: usize,
    depth: usize,
}

impl Parser<'_> {
    fn error(&self, what: &str) -> String {
        format!(
            "channel '{}': {what} at character {}; a weighted sum may hold {GRAMMAR}",
            self.text,
            self.pos + 1
        )
    }

    fn skip_spaces(&mut self) {
        while self.text[self.pos..].starts_with(' ') {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<char> {
        self.skip_spaces();
        self.text[self.pos..].chars().next()
    }

    fn expr(&mut self) -> Result<Linear, String> {
        let mut value = self.term()?;
        while let Some(op @ ('+' | '-')) = self.peek() {
            self.pos += 1;
            let sign = if op == '+' { 1.0 } else { -1.0 };
            value = value.plus(self.term()?, sign);
        }
        Ok(value)
    }

    fn term(&mut self) -> Result<Linear, String> {
        let mut value = self.factor()?;
        while let Some(op @ ('*' | '/')) = self.peek() {
            let at = self.pos;
            self.pos += 1;
            let right = self.factor()?;
            value = if op == '*' {
                if value.is_constant() {
                    right.scaled(value.constant)
                } else if right.is_constant() {
                    value.scaled(right.constant)
                } else {
                    self.pos = at;
                    return Err(self.error("a product of two channels is not a weighted sum"));
                }
            } else if !right.is_constant() {
                self.pos = at;
                return Err(self.error("division by a channel is not a weighted sum"));
            } else if right.constant == 0.0 {
                self.pos = at;
                return Err(self.error("division by zero"));
            } else {
                value.scaled(1.0 / right.constant)
            };
        }
        Ok(value)
    }

    fn factor(&mut self) -> Result<Linear, String> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(self.error(&format!("nesting deeper than {MAX_DEPTH} levels")));
        }
        let value = match self.peek() {
            Some('+') => {
                self.pos += 1;
                self.factor()?
            }
            Some('-') => {
                self.pos += 1;
                self.factor()?.scaled(-1.0)
            }
            Some('(') => {
                self.pos += 1;
                let inner = self.expr()?;
                if self.peek() != Some(')') {
                    return Err(self.error("expected ')'"));
                }
                self.pos += 1;
                inner
            }
            Some(c) if c.is_ascii_digit() || c == '.' => self.number()?,
            Some(c) if c.is_ascii_alphabetic() => self.name()?,
            Some(c) => return Err(self.error(&format!("unexpected '{c}'"))),
            None => return Err(self.error("unexpected end")),
        };
        self.depth -= 1;
        Ok(value)
    }

    fn number(&mut self) -> Result<Linear, String> {
        let start = self.pos;
        let bytes = self.text.as_bytes();
        let mut end = start;
        while end < bytes.len() && (bytes[end].is_ascii_digit() || bytes[end] == b'.') {
            end += 1;
        }
        // An exponent: e or E, an optional sign, digits.
        if end < bytes.len() && matches!(bytes[end], b'e' | b'E') {
            let mut exp = end + 1;
            if exp < bytes.len() && matches!(bytes[exp], b'+' | b'-') {
                exp += 1;
            }
            if exp < bytes.len() && bytes[exp].is_ascii_digit() {
                while exp < bytes.len() && bytes[exp].is_ascii_digit() {
                    exp += 1;
                }
                end = exp;
            }
        }
        let token = &self.text[start..end];
        match token.parse::<f64>() {
            Ok(v) if v.is_finite() && v.abs() <= MAX_WEIGHT => {
                self.pos = end;
                Ok(Linear::constant(v))
            }
            Ok(_) => Err(self.error(&format!(
                "number '{token}' is outside -{MAX_WEIGHT:e}..={MAX_WEIGHT:e}"
            ))),
            Err(_) => Err(self.error(&format!("'{token}' is not a number"))),
        }
    }

    fn name(&mut self) -> Result<Linear, String> {
        let start = self.pos;
        let rest = &self.text[start..];
        let len = rest
            .find(|c: char| !c.is_ascii_alphabetic())
            .unwrap_or(rest.len());
        let colour = match &rest[..len] {
            "r" | "red" => 0,
            "g" | "green" => 1,
            "b" | "blue" => 2,
            other => return Err(self.error(&format!("unknown name '{other}'"))),
        };
        self.pos += len;
        let mut weights = [0.0; 3];
        weights[colour] = 1.0;
        Ok(Linear {
            constant: 0.0,
            weights,
        })
    }
}

/// Parses a weighted sum of the colour channels into its red, green and blue weights.
///
/// # Errors
/// A message naming the expression and the character where it goes wrong: an unknown name or
/// character, unbalanced parentheses, a product of channels, a division by a channel or by
/// zero, a number or weight outside `-1e6..=1e6`, a constant term, or all weights zero.
pub(crate) fn parse_weighted_sum(text: &str) -> Result<[f64; 3], String> {
    if text.len() > MAX_LEN {
        return Err(format!(
            "channel expression of {} bytes is longer than the {MAX_LEN}-byte limit",
            text.len()
        ));
    }
    let mut parser = Parser {
        text,
        pos: 0,
        depth: 0,
    };
    let value = parser.expr()?;
    if let Some(c) = parser.peek() {
        return Err(parser.error(&format!("unexpected '{c}'")));
    }
    if value.constant != 0.0 {
        return Err(format!(
            "channel '{text}': a constant term ({}) is not allowed: a channel is a weighted sum \
             of r, g and b",
            value.constant
        ));
    }
    if value.is_constant() {
        return Err(format!("channel '{text}': every weight is zero"));
    }
    if let Some(w) = value
        .weights
        .iter()
        .find(|w| !w.is_finite() || w.abs() > MAX_WEIGHT)
    {
        return Err(format!(
            "channel '{text}': weight {w} is outside -{MAX_WEIGHT:e}..={MAX_WEIGHT:e}"
        ));
    }
    // `-0.0` and `0.0` are one weight (the weights compare and print as equal).
    Ok(value.weights.map(|w| w + 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_differences_and_scaled_groups_give_their_weights() {
        assert_eq!(parse_weighted_sum("r-g").unwrap(), [1.0, -1.0, 0.0]);
        assert_eq!(parse_weighted_sum("r-(g+b)/2").unwrap(), [1.0, -0.5, -0.5]);
        assert_eq!(
            parse_weighted_sum("1.0*r-0.5*g-0.5*b").unwrap(),
            [1.0, -0.5, -0.5]
        );
        assert_eq!(
            parse_weighted_sum(" 2 * ( red - green ) + blue/4 ").unwrap(),
            [2.0, -2.0, 0.25]
        );
        assert_eq!(parse_weighted_sum("-g*3+r").unwrap(), [1.0, -3.0, 0.0]);
        assert_eq!(parse_weighted_sum("1e-1*b+r").unwrap(), [1.0, 0.0, 0.1]);
        assert_eq!(parse_weighted_sum("r+g-g").unwrap(), [1.0, 0.0, 0.0]);
    }

    #[test]
    fn bad_expressions_say_what_and_where() {
        let err = |s: &str| parse_weighted_sum(s).unwrap_err();
        assert!(
            err("r*g").contains("product of two channels is not a weighted sum at character 2")
        );
        assert!(err("r/g").contains("division by a channel"));
        assert!(err("r/0").contains("division by zero"));
        assert!(err("r-(g+b").contains("expected ')'"));
        assert!(err("r-x").contains("unknown name 'x' at character 3"));
        assert!(err("r-g)").contains("unexpected ')' at character 4"));
        assert!(err("r-").contains("unexpected end"));
        assert!(err("r+1").contains("constant term (1)"));
        assert!(err("r-r").contains("every weight is zero"));
        assert!(err("1e9*r").contains("outside"));
        assert!(err("1..2*r").contains("'1..2' is not a number"));
        assert!(err("r%g").contains("unexpected '%'"));
        assert!(err(&"(".repeat(40)).contains("nesting deeper than 32"));
        assert!(err(&"r+".repeat(200)).contains("256-byte limit"));
    }
}
