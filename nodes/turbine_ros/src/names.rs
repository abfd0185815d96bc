//! ROS 2 name resolution: relative, absolute and `~` names against a node's namespace, then
//! remapping.

use crate::args::{ArgsError, Remap};

/// A validated node identity.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeIdentity {
    /// `/` or `/a/b`.
    pub namespace: String,
    /// Base name.
    pub name: String,
}

impl NodeIdentity {
    /// Checks the names: a namespace starting with `/`, segments and name of `[A-Za-z0-9_]`
    /// not starting with a digit.
    pub fn new(namespace: &str, name: &str) -> Result<Self, ArgsError> {
        let ns = if namespace.is_empty() {
            "/".to_string()
        } else if namespace.starts_with('/') {
            namespace.trim_end_matches('/').to_string()
        } else {
            format!("/{}", namespace.trim_end_matches('/'))
        };
        let ns = if ns.is_empty() { "/".to_string() } else { ns };
        for seg in ns.split('/').filter(|s| !s.is_empty()) {
            if !valid_token(seg) {
                return Err(ArgsError::BadName(format!(
                    "namespace `{namespace}`: `{seg}` is not a valid name segment"
                )));
            }
        }
        if !valid_token(name) {
            return Err(ArgsError::BadName(format!(
                "node name `{name}` must be letters, digits and `_`, not starting with a digit"
            )));
        }
        Ok(NodeIdentity {
            namespace: ns,
            name: name.to_string(),
        })
    }

    /// `/ns/name`.
    pub fn fully_qualified(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.name)
        } else {
            format!("{}/{}", self.namespace, self.name)
        }
    }

    /// The logger name of this node, as rcl forms it: `/ns/name` → `ns.name`.
    pub fn logger_name(&self) -> String {
        self.fully_qualified()
            .trim_start_matches('/')
            .replace('/', ".")
    }

    /// Expands a topic name: absolute stays, `~/x` → `/ns/node/x`, relative → `/ns/x`.
    pub fn expand(&self, topic: &str) -> String {
        if topic.starts_with('/') {
            topic.to_string()
        } else if let Some(rest) = topic.strip_prefix("~/") {
            format!("{}/{rest}", self.fully_qualified())
        } else if topic == "~" {
            self.fully_qualified()
        } else if self.namespace == "/" {
            format!("/{topic}")
        } else {
            format!("{}/{topic}", self.namespace)
        }
    }

    /// Expands `topic` and applies the first matching remap rule (rules compare expanded names,
    /// and a rule with a node prefix applies only to that node).
    pub fn resolve(&self, topic: &str, remaps: &[Remap]) -> String {
        let expanded = self.expand(topic);
        for r in remaps {
            if r.node.as_deref().is_some_and(|n| n != self.name) {
                continue;
            }
            if self.expand(&r.from) == expanded {
                return self.expand(&r.to);
            }
        }
        expanded
    }
}

fn valid_token(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with(|c: char| c.is_ascii_digit())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !s.contains("__")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expansion_and_remaps() {
        let n = NodeIdentity::new("/gamma_0_9", "plant").unwrap();
        assert_eq!(n.fully_qualified(), "/gamma_0_9/plant");
        assert_eq!(n.logger_name(), "gamma_0_9.plant");
        assert_eq!(n.expand("wind"), "/gamma_0_9/wind");
        assert_eq!(n.expand("/clock"), "/clock");
        assert_eq!(n.expand("~/state"), "/gamma_0_9/plant/state");
        let remaps = vec![
            Remap {
                node: Some("other".into()),
                from: "wind".into(),
                to: "/nope".into(),
            },
            Remap {
                node: None,
                from: "wind".into(),
                to: "/wind".into(),
            },
        ];
        assert_eq!(n.resolve("wind", &remaps), "/wind");
        assert_eq!(n.resolve("/gamma_0_9/wind", &remaps), "/wind");
        assert_eq!(n.resolve("energy", &remaps), "/gamma_0_9/energy");
        let root = NodeIdentity::new("", "replay").unwrap();
        assert_eq!(root.namespace, "/");
        assert_eq!(root.expand("wind"), "/wind");
        assert_eq!(NodeIdentity::new("a/b/", "x").unwrap().namespace, "/a/b");
    }

    #[test]
    fn invalid_names() {
        assert!(NodeIdentity::new("/ok", "9lives").is_err());
        assert!(NodeIdentity::new("/ok", "a-b").is_err());
        assert!(NodeIdentity::new("/bad-ns", "a").is_err());
        assert!(NodeIdentity::new("/ok", "").is_err());
        assert!(NodeIdentity::new("/ok", "a__b").is_err());
    }
}
