//! `--ros-args` as rcl parses them (`rcl/arguments.h`), which ros2-client does not do.
//!
//! `exe [app args] --ros-args [-r [node:]from:=to] [-p [node:]name:=value] [--params-file F]
//! [--log-level [logger:=]level] [-e /enclave] [--enable|disable-*-logs] [--] [app args]`;
//! several `--ros-args` blocks may appear.

use std::path::PathBuf;

use thiserror::Error;
use turbine_core::params::ParamValue;
use turbine_core::params::file::{ParamFileError, parse_value_text};

/// Errors in the command line.
#[derive(Debug, Error, PartialEq)]
pub enum ArgsError {
    /// A flag needs a value.
    #[error("--ros-args: `{flag}` needs a value")]
    MissingValue {
        /// The flag.
        flag: String,
    },
    /// A rule is not `from:=to` / `name:=value`.
    #[error("--ros-args: `{flag} {rule}`: expected {expected}")]
    BadRule {
        /// The flag.
        flag: String,
        /// The rule text.
        rule: String,
        /// What was expected.
        expected: &'static str,
    },
    /// An unknown flag inside `--ros-args`.
    #[error(
        "--ros-args: unknown argument `{0}` (known: -r/--remap, -p/--param, --params-file, --log-level, -e/--enclave, --log-file-name, --log-config-file, --enable-/--disable-stdout-logs, -rosout-logs, -external-lib-logs)"
    )]
    Unknown(String),
    /// A parameter value is not valid YAML.
    #[error(transparent)]
    Value(#[from] ParamFileError),
    /// A node or namespace name is invalid.
    #[error("--ros-args: {0}")]
    BadName(String),
}

/// A remapping rule.
#[derive(Clone, Debug, PartialEq)]
pub struct Remap {
    /// Restrict to this node name (`node:from:=to`).
    pub node: Option<String>,
    /// Name to replace.
    pub from: String,
    /// Replacement.
    pub to: String,
}

/// A `-p` parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamArg {
    /// Restrict to this node name.
    pub node: Option<String>,
    /// Parameter name.
    pub name: String,
    /// Value (parsed as YAML).
    pub value: ParamValue,
}

/// What the ROS arguments say.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// Arguments for the application (outside `--ros-args` blocks), program name excluded.
    pub app_args: Vec<String>,
    /// `-r __node:=name` (alias `__name`).
    pub node_name: Option<String>,
    /// `-r __ns:=/ns`.
    pub namespace: Option<String>,
    /// Topic and service remappings, in order.
    pub remaps: Vec<Remap>,
    /// `-p` parameters, in order.
    pub params: Vec<ParamArg>,
    /// `--params-file` files, in order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level` values (`info` or `logger:=info`).
    pub log_levels: Vec<String>,
    /// `-e/--enclave`.
    pub enclave: Option<String>,
    /// `--disable-rosout-logs` given.
    pub rosout_disabled: bool,
    /// `--disable-stdout-logs` given.
    pub stdout_disabled: bool,
}

fn split_rule<'a>(
    flag: &str,
    rule: &'a str,
    expected: &'static str,
) -> Result<(Option<&'a str>, &'a str, &'a str), ArgsError> {
    let bad = || ArgsError::BadRule {
        flag: flag.to_string(),
        rule: rule.to_string(),
        expected,
    };
    let (lhs, rhs) = rule.split_once(":=").ok_or_else(bad)?;
    // `node:from` — the node prefix has no '/' and the rule still has its `:=`.
    let (node, lhs) = match lhs.split_once(':') {
        Some((n, rest)) if !n.is_empty() && !n.contains('/') => (Some(n), rest),
        _ => (None, lhs),
    };
    if lhs.is_empty() {
        return Err(bad());
    }
    Ok((node, lhs, rhs))
}

impl RosArgs {
    /// Parses the arguments after the program name.
    pub fn parse<I, S>(args: I) -> Result<Self, ArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = RosArgs::default();
        let mut it = args.into_iter().map(Into::into).peekable();
        let mut in_ros = false;
        while let Some(arg) = it.next() {
            if !in_ros {
                if arg == "--ros-args" {
                    in_ros = true;
                } else {
                    out.app_args.push(arg);
                }
                continue;
            }
            let mut value = |flag: &str| {
                it.next().ok_or_else(|| ArgsError::MissingValue {
                    flag: flag.to_string(),
                })
            };
            match arg.as_str() {
                "--ros-args" => {}
                "--" => in_ros = false,
                "-r" | "--remap" => {
                    let rule = value(&arg)?;
                    let (node, from, to) = split_rule(&arg, &rule, "[node:]from:=to")?;
                    match from {
                        "__node" | "__name" => out.node_name = Some(to.to_string()),
                        "__ns" => out.namespace = Some(to.to_string()),
                        _ => out.remaps.push(Remap {
                            node: node.map(str::to_string),
                            from: from.to_string(),
                            to: to.to_string(),
                        }),
                    }
                }
                "-p" | "--param" => {
                    let rule = value(&arg)?;
                    let (node, name, text) = split_rule(&arg, &rule, "[node:]name:=value")?;
                    out.params.push(ParamArg {
                        node: node.map(str::to_string),
                        name: name.to_string(),
                        value: parse_value_text(name, text)?,
                    });
                }
                "--params-file" => out.params_files.push(PathBuf::from(value(&arg)?)),
                "--log-level" => out.log_levels.push(value(&arg)?),
                "-e" | "--enclave" => out.enclave = Some(value(&arg)?),
                "--log-file-name" | "--log-config-file" => {
                    value(&arg)?;
                }
                "--disable-rosout-logs" => out.rosout_disabled = true,
                "--enable-rosout-logs" => out.rosout_disabled = false,
                "--disable-stdout-logs" => out.stdout_disabled = true,
                "--enable-stdout-logs" => out.stdout_disabled = false,
                "--enable-external-lib-logs" | "--disable-external-lib-logs" => {}
                _ => return Err(ArgsError::Unknown(arg)),
            }
        }
        Ok(out)
    }

    /// The `-p` parameters that apply to node `name`.
    pub fn params_for<'a>(&'a self, node_name: &'a str) -> impl Iterator<Item = &'a ParamArg> + 'a {
        self.params
            .iter()
            .filter(move |p| p.node.as_deref().is_none_or(|n| n == node_name))
    }

    /// The log level for this node (the last plain `--log-level`, or `name:=level`).
    pub fn log_level(&self, logger: &str) -> Option<&str> {
        self.log_levels
            .iter()
            .rev()
            .find_map(|l| match l.split_once(":=") {
                Some((name, level)) if name == logger => Some(level),
                Some(_) => None,
                None => Some(l.as_str()),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<RosArgs, ArgsError> {
        RosArgs::parse(s.split_whitespace())
    }

    #[test]
    fn what_ros2_launch_passes() {
        let a = parse(
            "--replay x.csv --ros-args -r __node:=plant -r __ns:=/gamma_0_9 --params-file /tmp/launch_params_abc -p gamma:=0.9 -r wind:=/wind --log-level debug",
        )
        .unwrap();
        assert_eq!(a.app_args, vec!["--replay", "x.csv"]);
        assert_eq!(a.node_name.as_deref(), Some("plant"));
        assert_eq!(a.namespace.as_deref(), Some("/gamma_0_9"));
        assert_eq!(
            a.params_files,
            vec![PathBuf::from("/tmp/launch_params_abc")]
        );
        assert_eq!(a.params[0].name, "gamma");
        assert_eq!(a.params[0].value, ParamValue::Double(0.9));
        assert_eq!(
            a.remaps,
            vec![Remap {
                node: None,
                from: "wind".into(),
                to: "/wind".into()
            }]
        );
        assert_eq!(a.log_level("plant"), Some("debug"));
    }

    #[test]
    fn blocks_node_prefixes_and_aliases() {
        let a = parse(
            "a --ros-args -r __name:=n -p ctl:gain:=2 -r ctl:x:=y -- b --ros-args --remap p:=q --param s:='hi' --log-level other:=warn",
        )
        .unwrap();
        assert_eq!(a.app_args, vec!["a", "b"]);
        assert_eq!(a.node_name.as_deref(), Some("n"));
        assert_eq!(a.params[0].node.as_deref(), Some("ctl"));
        assert_eq!(a.params[0].value, ParamValue::Integer(2));
        assert_eq!(a.remaps[0].node.as_deref(), Some("ctl"));
        assert_eq!(a.remaps[1].from, "p");
        assert_eq!(a.params_for("other").count(), 1);
        assert_eq!(a.params_for("ctl").count(), 2);
        assert_eq!(a.params[1].value, ParamValue::String("hi".into()));
        assert_eq!(a.log_level("other"), Some("warn"));
        assert_eq!(a.log_level("x"), None);
    }

    #[test]
    fn bad_arguments() {
        assert_eq!(
            parse("--ros-args -r").unwrap_err().to_string(),
            "--ros-args: `-r` needs a value"
        );
        assert_eq!(
            parse("--ros-args -r a=b").unwrap_err().to_string(),
            "--ros-args: `-r a=b`: expected [node:]from:=to"
        );
        assert!(
            parse("--ros-args --frobnicate")
                .unwrap_err()
                .to_string()
                .starts_with("--ros-args: unknown argument `--frobnicate`")
        );
        assert!(matches!(
            parse("--ros-args -p g:=[1,a]").unwrap_err(),
            ArgsError::Value(_)
        ));
        assert!(parse("--ros-args -p :=3").is_err());
        assert!(parse("--ros-args --params-file").is_err());
    }
}
