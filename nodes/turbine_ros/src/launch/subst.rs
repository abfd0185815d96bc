//! The launch context of one file (its path, directory, launch arguments and pushed namespace)
//! and the `$(…)` substitutions: `$(var x)`, `$(env X [default])`, `$(dirname)`,
//! `$(find-pkg-share pkg)`, the loop variables `$(for-var name [default])` and `$(index name)`
//! (Kilted's `for_each` and `for`), and `$(eval …)` (the subset in [`super::eval`]).

use std::collections::BTreeMap;
use std::path::PathBuf;

use super::{LaunchError, ShareResolver};

pub(super) struct Context<'a> {
    pub(super) path: String,
    pub(super) dir: PathBuf,
    pub(super) vars: BTreeMap<String, String>,
    /// The variables of the enclosing `for_each` / `for` iterations.
    pub(super) for_vars: BTreeMap<String, String>,
    pub(super) namespace: Vec<String>,
    pub(super) share: ShareResolver<'a>,
}

impl Context<'_> {
    pub(super) fn err(&self, message: impl Into<String>) -> LaunchError {
        LaunchError::Structure {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    /// Applies `$(…)` substitutions.
    pub(super) fn subst(&self, text: &str) -> Result<String, LaunchError> {
        let mut out = String::new();
        let mut rest = text;
        while let Some(start) = rest.find("$(") {
            out.push_str(&rest[..start]);
            let after = &rest[start + 2..];
            // The matching parenthesis: substitutions nest, `$(eval "'$(var x)' != ''")`.
            let mut depth = 0usize;
            let end = after
                .char_indices()
                .find(|&(_, c)| match c {
                    '(' => {
                        depth += 1;
                        false
                    }
                    ')' if depth == 0 => true,
                    ')' => {
                        depth -= 1;
                        false
                    }
                    _ => false,
                })
                .map(|(i, _)| i)
                .ok_or_else(|| self.err(format!("unclosed substitution in `{text}`")))?;
            let inner = self.subst(&after[..end])?;
            let mut words = inner.split_whitespace();
            let kind = words.next().unwrap_or("");
            let args: Vec<&str> = words.collect();
            let value = match (kind, args.as_slice()) {
                ("eval", _) => {
                    let expr = inner.trim_start()["eval".len()..].trim();
                    super::eval::eval(expr).map_err(|why| {
                        self.err(format!(
                            "$(eval {expr}): {why}; this launcher evaluates Python's strings, \
                             True/False, ==, !=, in, not, and, or"
                        ))
                    })?
                }
                ("var", [name]) => self.vars.get(*name).cloned().ok_or_else(|| {
                    self.err(format!("$(var {name}): no launch argument `{name}`"))
                })?,
                ("env", [name]) => std::env::var(name).map_err(|_| {
                    self.err(format!("$(env {name}): environment variable not set"))
                })?,
                ("env", [name, default @ ..]) => {
                    std::env::var(name).unwrap_or_else(|_| default.join(" "))
                }
                ("for-var", [name, default @ ..]) => match self.for_vars.get(*name) {
                    Some(v) => v.clone(),
                    None if !default.is_empty() => default.join(" "),
                    None => {
                        return Err(self.err(format!(
                            "$(for-var {name}): no for_each variable `{name}` here"
                        )));
                    }
                },
                ("index", [name]) => self.for_vars.get(*name).cloned().ok_or_else(|| {
                    self.err(format!(
                        "$(index {name}): not inside a `for` loop named `{name}`"
                    ))
                })?,
                ("dirname", []) => self.dir.display().to_string(),
                ("find-pkg-share", [pkg]) => (self.share)(pkg)
                    .ok_or_else(|| self.err(format!("$(find-pkg-share {pkg}): package not found")))?
                    .display()
                    .to_string(),
                _ => return Err(self.err(format!("unsupported substitution `$({inner})`"))),
            };
            out.push_str(&value);
            rest = &after[end + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }

    pub(super) fn current_namespace(&self) -> Option<String> {
        if self.namespace.is_empty() {
            None
        } else {
            Some(format!("/{}", self.namespace.join("/")))
        }
    }
}
