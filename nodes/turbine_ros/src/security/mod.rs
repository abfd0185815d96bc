//! DDS Security as ROS 2 (SROS2) configures it: the environment ([`SecurityEnv`]), which enclave
//! of a keystore a participant uses (`SecurityEnv::enclave_dir`), and the keystore itself
//! (`keystore`, with the `security` feature: `turbine security create-keystore` /
//! `create-enclave`, for users without `ros2 security`).
//!
//! As rcl reads it: `ROS_SECURITY_ENABLE=true` turns security on; `ROS_SECURITY_STRATEGY`
//! `Enforce` makes a participant without a complete enclave refuse to start, `Permissive` (the
//! default) lets it run unsecured with a warning; `ROS_SECURITY_KEYSTORE` is the keystore; the
//! enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE`, else `--ros-args -e/--enclave`, else `/`, and
//! lives in `<keystore>/enclaves/<enclave>`. Values rcl would silently ignore (`ENABLE=yes`,
//! `STRATEGY=strict`) are named errors here.
//!
//! The participant side and the keystore need the cargo feature `security` (RustDDS's
//! security plugins, OpenSSL); a build without it reads the environment all the same and
//! refuses `ROS_SECURITY_ENABLE=true` by name rather than run unsecured.

use std::path::{Path, PathBuf};

use thiserror::Error;

pub mod grant;
#[cfg(feature = "security")]
pub mod keystore;

pub use grant::Grant;

/// The files of an enclave, as rmw_dds_common names them (RustDDS's ROS default names).
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// What a participant without a complete enclave does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Refuse to start.
    Enforce,
    /// Run unsecured, with a warning.
    Permissive,
}

/// Why security cannot be set up as the environment asks.
#[derive(Debug, Error, PartialEq)]
pub enum SecurityError {
    /// A variable has a value rcl does not define.
    #[error("{name}=`{value}`: must be {expected}")]
    BadValue {
        /// The variable.
        name: &'static str,
        /// Its value.
        value: String,
        /// What it may be.
        expected: &'static str,
    },
    /// Enforce with security on, but no keystore named.
    #[error(
        "ROS_SECURITY_ENABLE=true with ROS_SECURITY_STRATEGY=Enforce needs ROS_SECURITY_KEYSTORE (the keystore directory)"
    )]
    NoKeystore,
    /// Enforce, and the enclave lacks a file.
    #[error(
        "ROS_SECURITY_STRATEGY=Enforce: enclave `{enclave}` is incomplete: {missing} does not exist (create it with `turbine security create-enclave {keystore} {enclave}`)"
    )]
    Incomplete {
        /// The keystore.
        keystore: String,
        /// The enclave.
        enclave: String,
        /// The missing file.
        missing: String,
    },
    /// Security asked of a build without it.
    #[error(
        "ROS_SECURITY_ENABLE=true, but this build has no DDS Security (build with `--features turbine/security`, or run `scripts/test-security`)"
    )]
    NotBuilt,
    /// An enclave name that is no absolute ROS name.
    #[error("enclave `{0}`: must be an absolute name such as /turbine/generator_plant")]
    BadEnclave(String),
}

/// The security environment of a process.
#[derive(Debug, Clone, PartialEq)]
pub struct SecurityEnv {
    /// `ROS_SECURITY_ENABLE=true`.
    pub enabled: bool,
    /// `ROS_SECURITY_STRATEGY`.
    pub strategy: Strategy,
    /// `ROS_SECURITY_KEYSTORE`.
    pub keystore: Option<PathBuf>,
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE`.
    pub enclave_override: Option<String>,
}

/// Where a participant stands, once the environment and its enclave are read.
#[derive(Debug, Clone, PartialEq)]
pub enum Secured {
    /// Security is off.
    Off,
    /// Secured with the enclave in this directory.
    With(PathBuf),
    /// Permissive and the enclave is incomplete: unsecured, and why.
    Unsecured(String),
}

impl SecurityEnv {
    /// Reads the process environment.
    pub fn from_env() -> Result<Self, SecurityError> {
        Self::from_vars(|name| std::env::var(name).ok())
    }

    /// Reads the variables from `get` (the environment, or a test's table).
    pub fn from_vars(get: impl Fn(&str) -> Option<String>) -> Result<Self, SecurityError> {
        let enabled = match get("ROS_SECURITY_ENABLE").as_deref() {
            None | Some("") | Some("false") => false,
            Some("true") => true,
            Some(other) => {
                return Err(SecurityError::BadValue {
                    name: "ROS_SECURITY_ENABLE",
                    value: other.into(),
                    expected: "true or false",
                });
            }
        };
        let strategy = match get("ROS_SECURITY_STRATEGY").as_deref() {
            None | Some("") | Some("Permissive") => Strategy::Permissive,
            Some("Enforce") => Strategy::Enforce,
            Some(other) => {
                return Err(SecurityError::BadValue {
                    name: "ROS_SECURITY_STRATEGY",
                    value: other.into(),
                    expected: "Enforce or Permissive",
                });
            }
        };
        let nonempty = |name| get(name).filter(|v| !v.is_empty());
        Ok(SecurityEnv {
            enabled,
            strategy,
            keystore: nonempty("ROS_SECURITY_KEYSTORE").map(PathBuf::from),
            enclave_override: nonempty("ROS_SECURITY_ENCLAVE_OVERRIDE"),
        })
    }

    /// The enclave of a participant whose command line names `enclave_arg` (`-e`), as rcl
    /// chooses it.
    pub fn enclave(&self, enclave_arg: Option<&str>) -> String {
        self.enclave_override
            .clone()
            .or_else(|| enclave_arg.map(String::from))
            .unwrap_or_else(|| "/".into())
    }

    /// What the participant with enclave argument `enclave_arg` does.
    pub fn secured(&self, enclave_arg: Option<&str>) -> Result<Secured, SecurityError> {
        if !self.enabled {
            return Ok(Secured::Off);
        }
        let enclave = self.enclave(enclave_arg);
        let Some(keystore) = &self.keystore else {
            return match self.strategy {
                Strategy::Enforce => Err(SecurityError::NoKeystore),
                Strategy::Permissive => Ok(Secured::Unsecured(
                    "ROS_SECURITY_ENABLE=true but no ROS_SECURITY_KEYSTORE".into(),
                )),
            };
        };
        let dir = enclave_dir(keystore, &enclave)?;
        match ENCLAVE_FILES
            .iter()
            .map(|f| dir.join(f))
            .find(|p| !p.is_file())
        {
            None => Ok(Secured::With(dir)),
            Some(missing) => match self.strategy {
                Strategy::Enforce => Err(SecurityError::Incomplete {
                    keystore: keystore.display().to_string(),
                    enclave,
                    missing: missing.display().to_string(),
                }),
                Strategy::Permissive => Ok(Secured::Unsecured(format!(
                    "enclave `{enclave}` is incomplete ({} does not exist)",
                    missing.display()
                ))),
            },
        }
    }
}

/// `<keystore>/enclaves/<enclave>` for an absolute enclave name (`/` is the keystore's root
/// enclave, `enclaves/` itself).
pub fn enclave_dir(keystore: &Path, enclave: &str) -> Result<PathBuf, SecurityError> {
    let bad = || SecurityError::BadEnclave(enclave.into());
    let rest = enclave.strip_prefix('/').ok_or_else(bad)?;
    let mut dir = keystore.join("enclaves");
    for part in rest.split('/').filter(|p| !p.is_empty()) {
        if part == "."
            || part == ".."
            || !part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            return Err(bad());
        }
        dir.push(part);
    }
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &[(&str, &str)]) -> Result<SecurityEnv, SecurityError> {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        SecurityEnv::from_vars(|name| vars.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone()))
    }

    #[test]
    fn off_unless_enabled() {
        assert_eq!(env(&[]).unwrap().secured(None).unwrap(), Secured::Off);
        let e = env(&[
            ("ROS_SECURITY_ENABLE", "false"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
        ]);
        assert_eq!(e.unwrap().secured(Some("/a")).unwrap(), Secured::Off);
    }

    #[test]
    fn bad_values_are_named() {
        let e = env(&[("ROS_SECURITY_ENABLE", "yes")]).unwrap_err();
        assert!(e.to_string().contains("ROS_SECURITY_ENABLE=`yes`"), "{e}");
        let e = env(&[("ROS_SECURITY_STRATEGY", "strict")]).unwrap_err();
        assert!(e.to_string().contains("Enforce or Permissive"), "{e}");
        for bad in ["turbine", "/a/../b", "/a b", "/a/./b"] {
            assert!(enclave_dir(Path::new("/k"), bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_enclave_is_the_override_then_the_argument_then_root() {
        let e = env(&[]).unwrap();
        assert_eq!(e.enclave(None), "/");
        assert_eq!(
            e.enclave(Some("/turbine/generator_plant")),
            "/turbine/generator_plant"
        );
        let e = env(&[("ROS_SECURITY_ENCLAVE_OVERRIDE", "/other")]).unwrap();
        assert_eq!(e.enclave(Some("/turbine/generator_plant")), "/other");
        assert_eq!(
            enclave_dir(Path::new("/k"), "/turbine/generator_plant").unwrap(),
            Path::new("/k/enclaves/turbine/generator_plant")
        );
        assert_eq!(
            enclave_dir(Path::new("/k"), "/").unwrap(),
            Path::new("/k/enclaves")
        );
    }

    #[test]
    fn enforce_refuses_an_incomplete_enclave_and_permissive_runs_unsecured() {
        let dir = tempfile::tempdir().unwrap();
        let ks = dir.path().to_str().unwrap();
        let enforce = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", ks),
        ])
        .unwrap();
        let e = enforce
            .secured(Some("/turbine/generator_plant"))
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("enclave `/turbine/generator_plant` is incomplete")
                && e.to_string().contains("identity_ca.cert.pem"),
            "{e}"
        );
        let permissive = SecurityEnv {
            strategy: Strategy::Permissive,
            ..enforce.clone()
        };
        assert!(matches!(
            permissive
                .secured(Some("/turbine/generator_plant"))
                .unwrap(),
            Secured::Unsecured(_)
        ));
        // Complete: secured with that directory.
        let enclave = dir.path().join("enclaves/turbine/generator_plant");
        std::fs::create_dir_all(&enclave).unwrap();
        for f in ENCLAVE_FILES {
            std::fs::write(enclave.join(f), "x").unwrap();
        }
        assert_eq!(
            enforce.secured(Some("/turbine/generator_plant")).unwrap(),
            Secured::With(enclave)
        );
        let no_keystore = SecurityEnv {
            keystore: None,
            ..enforce
        };
        assert_eq!(
            no_keystore.secured(None).unwrap_err(),
            SecurityError::NoKeystore
        );
    }
}
