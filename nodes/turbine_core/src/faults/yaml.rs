//! A YAML tree that remembers the line of every node, so that scenario errors can name it.
//!
//! yaml-rust2 0.10 has no marked tree of its own; its parser hands out an event stream with a
//! marker per event, which this builds into [`Node`]s.

use yaml_rust2::parser::{MarkedEventReceiver, Parser};
use yaml_rust2::scanner::{Marker, ScanError, TScalarStyle};
use yaml_rust2::{Event, Yaml};

/// A YAML node and where it starts.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Node {
    /// The value.
    pub value: Value,
    /// 1-based line.
    pub line: usize,
}

/// A YAML value: a scalar (typed as yaml-rust2 types plain scalars), a list or a map.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Value {
    /// A scalar; quoted scalars are always strings.
    Scalar(Yaml),
    /// A sequence.
    Seq(Vec<Node>),
    /// A mapping in file order: key text, the key's line, the value.
    Map(Vec<(String, usize, Node)>),
}

/// Why a text is not a usable YAML tree.
#[derive(Debug)]
pub(crate) enum TreeError {
    /// The scanner or parser failed.
    Syntax(ScanError),
    /// The YAML is valid, but a key is not a scalar or appears twice: line and message.
    Structure(usize, String),
}

enum Frame {
    Seq(Vec<Node>, usize, usize),
    /// Entries, a pending key (text, line), the map's line, the anchor id.
    Map(
        Vec<(String, usize, Node)>,
        Option<(String, usize)>,
        usize,
        usize,
    ),
}

#[derive(Default)]
struct Builder {
    stack: Vec<Frame>,
    docs: Vec<Node>,
    anchors: Vec<(usize, Node)>,
    error: Option<(usize, String)>,
}

impl Builder {
    fn insert(&mut self, node: Node, anchor: usize) {
        if anchor > 0 {
            self.anchors.push((anchor, node.clone()));
        }
        match self.stack.last_mut() {
            None => self.docs.push(node),
            Some(Frame::Seq(items, _, _)) => items.push(node),
            Some(Frame::Map(entries, pending, _, _)) => match pending.take() {
                None => match &node.value {
                    Value::Scalar(y) => {
                        *pending = Some((scalar_text(y), node.line));
                    }
                    _ => {
                        self.error
                            .get_or_insert((node.line, "a map key must be a plain name".into()));
                        // Keep the structure consistent: use a placeholder key.
                        *pending = Some((String::new(), node.line));
                    }
                },
                Some((key, line)) => {
                    if entries.iter().any(|(k, _, _)| *k == key) {
                        self.error
                            .get_or_insert((line, format!("duplicate key `{key}`")));
                    }
                    entries.push((key, line, node));
                }
            },
        }
    }
}

impl MarkedEventReceiver for Builder {
    fn on_event(&mut self, ev: Event, mark: Marker) {
        let line = mark.line();
        match ev {
            Event::SequenceStart(anchor, _) => {
                self.stack.push(Frame::Seq(Vec::new(), line, anchor))
            }
            Event::MappingStart(anchor, _) => {
                self.stack.push(Frame::Map(Vec::new(), None, line, anchor));
            }
            Event::SequenceEnd | Event::MappingEnd => {
                let (node, anchor) = match self.stack.pop() {
                    Some(Frame::Seq(items, line, a)) => (
                        Node {
                            value: Value::Seq(items),
                            line,
                        },
                        a,
                    ),
                    Some(Frame::Map(entries, _, line, a)) => (
                        Node {
                            value: Value::Map(entries),
                            line,
                        },
                        a,
                    ),
                    None => return,
                };
                self.insert(node, anchor);
            }
            Event::Scalar(text, style, anchor, _) => {
                let y = if style == TScalarStyle::Plain {
                    Yaml::from_str(&text)
                } else {
                    Yaml::String(text)
                };
                self.insert(
                    Node {
                        value: Value::Scalar(y),
                        line,
                    },
                    anchor,
                );
            }
            Event::Alias(id) => {
                let found = self.anchors.iter().rev().find(|(a, _)| *a == id);
                let node = match found {
                    // The alias's own line is more useful in messages than the anchor's.
                    Some((_, n)) => Node {
                        value: n.value.clone(),
                        line,
                    },
                    None => Node {
                        value: Value::Scalar(Yaml::Null),
                        line,
                    },
                };
                self.insert(node, 0);
            }
            _ => {}
        }
    }
}

fn scalar_text(y: &Yaml) -> String {
    match y {
        Yaml::String(s) | Yaml::Real(s) => s.clone(),
        Yaml::Integer(i) => i.to_string(),
        Yaml::Boolean(b) => b.to_string(),
        Yaml::Null => "~".into(),
        _ => String::new(),
    }
}

/// Parses one YAML document (an empty text gives `None`).
pub(crate) fn parse(text: &str) -> Result<Option<Node>, TreeError> {
    let mut builder = Builder::default();
    let mut parser = Parser::new_from_str(text);
    parser.load(&mut builder, true).map_err(TreeError::Syntax)?;
    if let Some((line, message)) = builder.error {
        return Err(TreeError::Structure(line, message));
    }
    match builder.docs.len() {
        0 => Ok(None),
        1 => Ok(builder.docs.pop()),
        _ => Err(TreeError::Structure(
            builder.docs[1].line,
            "a scenario file holds one YAML document".into(),
        )),
    }
}

/// A scalar as text for messages (`-0.5`, `.nan`, `'x'`).
pub(crate) fn show(node: &Node) -> String {
    match &node.value {
        Value::Scalar(Yaml::String(s)) => format!("'{s}'"),
        Value::Scalar(y) => scalar_text(y),
        Value::Seq(_) => "a list".into(),
        Value::Map(_) => "a map".into(),
    }
}

/// A YAML real, including `.inf`, `-.inf` and `.nan`.
pub(crate) fn parse_real(r: &str) -> Option<f64> {
    match r {
        ".inf" | ".Inf" | ".INF" | "+.inf" | "+.Inf" | "+.INF" => Some(f64::INFINITY),
        "-.inf" | "-.Inf" | "-.INF" => Some(f64::NEG_INFINITY),
        ".nan" | ".NaN" | ".NAN" => Some(f64::NAN),
        _ => r.parse().ok(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_of_nodes() {
        let text = "seed: 1\ntorque:\n  - at: 2017-05-01\n    scale: 0.9\nsensors:\n  wind_speed: {gain: 1.0,\n    bias: 2}\n";
        let root = parse(text).unwrap().unwrap();
        let Value::Map(top) = &root.value else {
            panic!("{root:?}")
        };
        assert_eq!((top[0].0.as_str(), top[0].1), ("seed", 1));
        assert_eq!(top[0].2.line, 1);
        let Value::Seq(items) = &top[1].2.value else {
            panic!()
        };
        let Value::Map(e) = &items[0].value else {
            panic!()
        };
        assert_eq!((e[1].0.as_str(), e[1].1, e[1].2.line), ("scale", 4, 4));
        let Value::Map(s) = &top[2].2.value else {
            panic!()
        };
        let Value::Map(w) = &s[0].2.value else {
            panic!()
        };
        assert_eq!((w[1].0.as_str(), w[1].1), ("bias", 7));
        assert_eq!(show(&w[1].2), "2");
    }

    #[test]
    fn bad_trees() {
        assert!(matches!(
            parse("a: 1\na: 2\n"),
            Err(TreeError::Structure(2, _))
        ));
        assert!(matches!(parse("a: [1\n"), Err(TreeError::Syntax(_))));
        assert_eq!(parse("").unwrap(), None);
        assert_eq!(parse_real(".nan").map(f64::is_nan), Some(true));
        assert_eq!(parse_real("-.inf"), Some(f64::NEG_INFINITY));
    }
}
