//! `$(eval …)`: the subset of Python that launch conditions need, evaluated without Python.
//!
//! Quoted strings (`'…'` or `"…"`), `True`/`False`, the comparisons `==` and `!=`, substring
//! membership `in` / `not in`, and `not`, `and`, `or` with Python's precedence and parentheses.
//! That is enough for a condition on a launch argument (`'$(var record)' != ''`) and for a
//! loop's selection (`',$(for-var index),' in ',$(var turbines),'`), and every such expression
//! means the same to `ros2 launch`. Anything else is an error naming the expression, never a
//! guess.

/// A value of the subset: Python's `str` or `bool`.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    Str(String),
    Bool(bool),
}

impl Value {
    fn truth(&self) -> bool {
        match self {
            Value::Str(s) => !s.is_empty(),
            Value::Bool(b) => *b,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Str(String),
    Bool(bool),
    Eq,
    Ne,
    In,
    Not,
    And,
    Or,
    Open,
    Close,
}

/// Evaluates `expr` (one pair of outer double quotes, as launch files write it, is taken off);
/// `true`/`false` as launch conditions read them, or why it cannot be evaluated.
pub(super) fn eval(expr: &str) -> Result<String, String> {
    let trimmed = expr.trim();
    // `$(eval "'a' == 'b'")`: the quotes belong to the launch file, not to Python.
    let body = match trimmed.strip_prefix('"').and_then(|e| e.strip_suffix('"')) {
        Some(inner) if tokens(inner).is_ok() => inner,
        _ => trimmed,
    };
    let tokens = tokens(body)?;
    let mut parser = Parser { tokens, at: 0 };
    let value = parser.or()?;
    if parser.at != parser.tokens.len() {
        return Err(format!(
            "unexpected {:?} after a complete expression",
            parser.tokens[parser.at]
        ));
    }
    Ok(match value {
        Value::Bool(b) => b.to_string(),
        // A bare string is the result of a string expression; conditions then read it.
        Value::Str(s) => s,
    })
}

fn tokens(text: &str) -> Result<Vec<Token>, String> {
    let mut out = Vec::new();
    let mut chars = text.char_indices().peekable();
    while let Some(&(i, c)) = chars.peek() {
        match c {
            c if c.is_whitespace() => {
                chars.next();
            }
            '\'' | '"' => {
                chars.next();
                let mut s = String::new();
                let mut closed = false;
                for (_, d) in chars.by_ref() {
                    if d == c {
                        closed = true;
                        break;
                    }
                    s.push(d);
                }
                if !closed {
                    return Err(format!("unterminated string starting at column {}", i + 1));
                }
                out.push(Token::Str(s));
            }
            '(' | ')' => {
                chars.next();
                out.push(if c == '(' { Token::Open } else { Token::Close });
            }
            '=' | '!' => {
                chars.next();
                if chars.next_if(|&(_, d)| d == '=').is_none() {
                    return Err(format!("`{c}` at column {} is not `==` or `!=`", i + 1));
                }
                out.push(if c == '=' { Token::Eq } else { Token::Ne });
            }
            c if c.is_ascii_alphabetic() => {
                let mut word = String::new();
                while let Some((_, d)) =
                    chars.next_if(|&(_, d)| d.is_ascii_alphanumeric() || d == '_')
                {
                    word.push(d);
                }
                out.push(match word.as_str() {
                    "True" => Token::Bool(true),
                    "False" => Token::Bool(false),
                    "in" => Token::In,
                    "not" => Token::Not,
                    "and" => Token::And,
                    "or" => Token::Or,
                    other => {
                        return Err(format!(
                            "`{other}` (only strings, True, False, ==, !=, in, not, and, or)"
                        ));
                    }
                });
            }
            other => {
                return Err(format!(
                    "`{other}` at column {} (only strings, True, False, ==, !=, in, not, and, or)",
                    i + 1
                ));
            }
        }
    }
    Ok(out)
}

/// Recursive descent in Python's order: `or` < `and` < `not` < comparisons.
struct Parser {
    tokens: Vec<Token>,
    at: usize,
}

impl Parser {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.at)
    }

    fn eat(&mut self, t: &Token) -> bool {
        if self.peek() == Some(t) {
            self.at += 1;
            true
        } else {
            false
        }
    }

    fn or(&mut self) -> Result<Value, String> {
        let mut v = self.and()?;
        while self.eat(&Token::Or) {
            let w = self.and()?;
            // Python's `or` gives an operand; both are evaluated here (no side effects).
            v = if v.truth() { v } else { w };
        }
        Ok(v)
    }

    fn and(&mut self) -> Result<Value, String> {
        let mut v = self.not()?;
        while self.eat(&Token::And) {
            let w = self.not()?;
            v = if v.truth() { w } else { v };
        }
        Ok(v)
    }

    fn not(&mut self) -> Result<Value, String> {
        if self.eat(&Token::Not) {
            return Ok(Value::Bool(!self.not()?.truth()));
        }
        self.comparison()
    }

    fn comparison(&mut self) -> Result<Value, String> {
        let left = self.atom()?;
        let negated_in =
            self.peek() == Some(&Token::Not) && self.tokens.get(self.at + 1) == Some(&Token::In);
        let op = match self.peek() {
            Some(Token::Eq) | Some(Token::Ne) | Some(Token::In) => self.tokens[self.at].clone(),
            _ if negated_in => {
                self.at += 1;
                Token::In
            }
            _ => return Ok(left),
        };
        self.at += 1;
        let right = self.atom()?;
        let result = match op {
            Token::Eq => left == right,
            Token::Ne => left != right,
            _ => match (&left, &right) {
                (Value::Str(needle), Value::Str(hay)) => {
                    hay.contains(needle.as_str()) != negated_in
                }
                _ => return Err("`in` needs two strings".into()),
            },
        };
        if matches!(self.peek(), Some(Token::Eq | Token::Ne | Token::In)) {
            return Err("chained comparisons are not evaluated here".into());
        }
        Ok(Value::Bool(result))
    }

    fn atom(&mut self) -> Result<Value, String> {
        match self.tokens.get(self.at).cloned() {
            Some(Token::Str(s)) => {
                self.at += 1;
                Ok(Value::Str(s))
            }
            Some(Token::Bool(b)) => {
                self.at += 1;
                Ok(Value::Bool(b))
            }
            Some(Token::Open) => {
                self.at += 1;
                let v = self.or()?;
                if !self.eat(&Token::Close) {
                    return Err("a `(` is not closed".into());
                }
                Ok(v)
            }
            Some(t) => Err(format!(
                "expected a string, True, False or `(`, found {t:?}"
            )),
            None => Err("the expression ends too early".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::eval;

    #[test]
    fn comparisons_and_literals() {
        assert_eq!(eval("\"'/tmp/b' != ''\"").unwrap(), "true");
        assert_eq!(eval("'' != ''").unwrap(), "false");
        assert_eq!(eval("\"a\" == 'a'").unwrap(), "true");
        assert_eq!(eval("True").unwrap(), "true");
        assert_eq!(eval("not False").unwrap(), "true");
        // A `!=` inside a string is part of the string.
        assert_eq!(eval("'a!=b' == 'a!=b'").unwrap(), "true");
    }

    #[test]
    fn membership_selects_a_loops_items() {
        let select = |index: &str, list: &str| {
            eval(&format!(
                "\"'{list}' == 'all' or ',{index},' in ',{list},'\""
            ))
            .unwrap()
        };
        assert_eq!(select("1", "all"), "true");
        assert_eq!(select("1", "0,1,3"), "true");
        assert_eq!(select("1", "10,11"), "false");
        assert_eq!(select("2", ""), "false");
        assert_eq!(eval("'x' not in 'abc'").unwrap(), "true");
    }

    #[test]
    fn precedence_is_pythons() {
        // `or` binds weaker than `and`, `not` stronger than both.
        assert_eq!(eval("True or False and False").unwrap(), "true");
        assert_eq!(eval("(True or False) and False").unwrap(), "false");
        assert_eq!(eval("not 'a' == 'b' and 'c' in 'abc'").unwrap(), "true");
    }

    #[test]
    fn what_it_does_not_evaluate_is_an_error() {
        for bad in [
            "1 + 2",
            "'a' ==",
            "('a' == 'a'",
            "'a",
            "x == 'a'",
            "'a' == 'a' == 'a'",
            "= 'a'",
        ] {
            assert!(eval(bad).is_err(), "{bad}");
        }
    }
}
