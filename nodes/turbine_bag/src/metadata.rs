//! `metadata.yaml` of a rosbag2 bag: written in the layout of rosbag2 Jazzy (version 9) or Humble
//! (version 5), read from any version 1–9 (only the fields this project uses are required).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use yaml_rust2::{Yaml, YamlLoader};

use crate::BagError;

/// Metadata versions this writer produces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MetadataVersion {
    /// rosbag2 Humble: QoS as an embedded YAML string with numeric policies; no type hash, no
    /// custom data, no distro.
    V5,
    /// rosbag2 Jazzy and later: QoS as a YAML list with policy names.
    V9,
}

impl MetadataVersion {
    /// The number in `version:`.
    pub fn number(self) -> u32 {
        match self {
            MetadataVersion::V5 => 5,
            MetadataVersion::V9 => 9,
        }
    }

    /// From the number (5 or 9).
    pub fn from_number(n: u32) -> Option<Self> {
        match n {
            5 => Some(MetadataVersion::V5),
            9 => Some(MetadataVersion::V9),
            _ => None,
        }
    }
}

/// The QoS a publisher offered, as rosbag2 stores it per topic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OfferedQos {
    /// KEEP_LAST depth; `None` for KEEP_ALL.
    pub depth: Option<u32>,
    /// RELIABLE (else BEST_EFFORT).
    pub reliable: bool,
    /// TRANSIENT_LOCAL (else VOLATILE).
    pub transient_local: bool,
}

impl OfferedQos {
    /// One QoS entry as a YAML mapping at `indent` (v9 policy names or v5 numbers).
    fn yaml(&self, version: MetadataVersion, indent: &str) -> String {
        // Durations left at their defaults: "infinite", as each distro prints it.
        let (names, inf_sec, inf_nsec) = match version {
            MetadataVersion::V9 => (true, "9223372036", "854775807"),
            MetadataVersion::V5 => (false, "2147483647", "4294967295"),
        };
        let pick = |name: &'static str, number: &'static str| if names { name } else { number };
        let history = match self.depth {
            Some(_) => pick("keep_last", "1"),
            None => pick("keep_all", "2"),
        };
        let reliability = if self.reliable {
            pick("reliable", "1")
        } else {
            pick("best_effort", "2")
        };
        let durability = if self.transient_local {
            pick("transient_local", "1")
        } else {
            pick("volatile", "2")
        };
        let duration = |key: &str| {
            format!("{indent}  {key}:\n{indent}    sec: {inf_sec}\n{indent}    nsec: {inf_nsec}\n")
        };
        format!(
            "{indent}- history: {history}\n{indent}  depth: {}\n{indent}  reliability: {reliability}\n{indent}  durability: {durability}\n{}{}{indent}  liveliness: {}\n{}{indent}  avoid_ros_namespace_conventions: false\n",
            self.depth.unwrap_or(0),
            duration("deadline"),
            duration("lifespan"),
            pick("automatic", "1"),
            duration("liveliness_lease_duration"),
        )
    }

    /// The list of offered profiles as rosbag2 writes it into MCAP channel metadata and, for
    /// version 5, into `metadata.yaml` as a string.
    pub fn list_yaml(profiles: &[OfferedQos], version: MetadataVersion) -> String {
        if profiles.is_empty() {
            return "[]".to_string();
        }
        profiles.iter().map(|q| q.yaml(version, "")).collect()
    }

    fn from_yaml(y: &Yaml) -> Option<OfferedQos> {
        let text = |k: &str| match &y[k] {
            Yaml::String(s) => Some(s.to_ascii_lowercase()),
            Yaml::Integer(i) => Some(i.to_string()),
            _ => None,
        };
        let history = text("history")?;
        let depth = y["depth"].as_i64().unwrap_or(0).max(0) as u32;
        Some(OfferedQos {
            depth: match history.as_str() {
                "keep_all" | "2" => None,
                _ => Some(depth),
            },
            reliable: matches!(text("reliability").as_deref(), Some("reliable" | "1")),
            transient_local: matches!(text("durability").as_deref(), Some("transient_local" | "1")),
        })
    }

    /// Parses a QoS list given either as YAML (v9) or as a YAML string (v5, or MCAP metadata).
    pub fn parse_list(y: &Yaml) -> Vec<OfferedQos> {
        match y {
            Yaml::Array(items) => items.iter().filter_map(OfferedQos::from_yaml).collect(),
            // One level only: a string that parses to a string again is no list (recursing on
            // it never ended: found by fuzz/fuzz_targets/bag.rs).
            Yaml::String(s) => match YamlLoader::load_from_str(s)
                .ok()
                .and_then(|d| d.into_iter().next())
            {
                Some(Yaml::Array(items)) => {
                    items.iter().filter_map(OfferedQos::from_yaml).collect()
                }
                _ => Vec::new(),
            },
            _ => Vec::new(),
        }
    }
}

/// One topic of the bag.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicRecord {
    /// ROS name, e.g. `/gamma_0_9/generator_state`.
    pub name: String,
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// `cdr`.
    pub serialization_format: String,
    /// The publishers' QoS.
    pub offered_qos: Vec<OfferedQos>,
    /// `RIHS01_…`, or empty when unknown.
    pub type_description_hash: String,
    /// Messages of this topic in the bag.
    pub message_count: u64,
}

/// One storage file of the bag.
#[derive(Clone, Debug, PartialEq)]
pub struct FileRecord {
    /// Relative to the bag directory.
    pub path: String,
    /// Earliest log time [ns since the epoch].
    pub starting_time_ns: u64,
    /// Latest minus earliest log time \[ns\].
    pub duration_ns: u64,
    /// Messages in the file.
    pub message_count: u64,
}

/// The content of `metadata.yaml`.
#[derive(Clone, Debug, PartialEq)]
pub struct BagMetadata {
    /// `version:` (1–9).
    pub version: u32,
    /// `mcap` or `sqlite3`.
    pub storage_identifier: String,
    /// Latest minus earliest log time \[ns\].
    pub duration_ns: u64,
    /// Earliest log time [ns since the epoch].
    pub starting_time_ns: u64,
    /// Messages in the bag.
    pub message_count: u64,
    /// The topics.
    pub topics: Vec<TopicRecord>,
    /// Empty: uncompressed.
    pub compression_format: String,
    /// Empty: uncompressed.
    pub compression_mode: String,
    /// The storage files.
    pub relative_file_paths: Vec<String>,
    /// Per file.
    pub files: Vec<FileRecord>,
    /// Free key–value pairs (version ≥ 6).
    pub custom_data: BTreeMap<String, String>,
    /// ROS distribution that wrote the bag (version ≥ 8).
    pub ros_distro: String,
}

/// A YAML double-quoted scalar.
fn quoted(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\x{:02x}", c as u32);
            }
            // What YAML takes for line breaks or non-printable inside quotes (a topic name from
            // a hostile MCAP file would otherwise change the document's structure).
            c if ('\u{7f}'..='\u{9f}').contains(&c)
                || matches!(c, '\u{2028}' | '\u{2029}' | '\u{feff}')
                || matches!(c, '\u{fffe}' | '\u{ffff}') =>
            {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

impl BagMetadata {
    /// The `metadata.yaml` text in the layout of `version` (5 or 9).
    pub fn to_yaml(&self, version: MetadataVersion) -> String {
        let mut y = String::from("rosbag2_bagfile_information:\n");
        let _ = writeln!(y, "  version: {}", version.number());
        let _ = writeln!(y, "  storage_identifier: {}", self.storage_identifier);
        let _ = writeln!(y, "  duration:\n    nanoseconds: {}", self.duration_ns);
        let _ = writeln!(
            y,
            "  starting_time:\n    nanoseconds_since_epoch: {}",
            self.starting_time_ns
        );
        let _ = writeln!(y, "  message_count: {}", self.message_count);
        y.push_str("  topics_with_message_count:");
        if self.topics.is_empty() {
            y.push_str(" []");
        }
        y.push('\n');
        for t in &self.topics {
            y.push_str("    - topic_metadata:\n");
            let _ = writeln!(y, "        name: {}", quoted(&t.name));
            let _ = writeln!(y, "        type: {}", quoted(&t.type_name));
            let _ = writeln!(
                y,
                "        serialization_format: {}",
                quoted(&t.serialization_format)
            );
            match version {
                MetadataVersion::V9 => {
                    if t.offered_qos.is_empty() {
                        y.push_str("        offered_qos_profiles: []\n");
                    } else {
                        y.push_str("        offered_qos_profiles:\n");
                        for q in &t.offered_qos {
                            y.push_str(&q.yaml(version, "          "));
                        }
                    }
                    let _ = writeln!(
                        y,
                        "        type_description_hash: {}",
                        quoted(&t.type_description_hash)
                    );
                }
                MetadataVersion::V5 => {
                    let _ = writeln!(
                        y,
                        "        offered_qos_profiles: {}",
                        quoted(&OfferedQos::list_yaml(&t.offered_qos, version))
                    );
                }
            }
            let _ = writeln!(y, "      message_count: {}", t.message_count);
        }
        let _ = writeln!(
            y,
            "  compression_format: {}",
            quoted(&self.compression_format)
        );
        let _ = writeln!(y, "  compression_mode: {}", quoted(&self.compression_mode));
        y.push_str("  relative_file_paths:\n");
        for p in &self.relative_file_paths {
            let _ = writeln!(y, "    - {}", quoted(p));
        }
        y.push_str("  files:\n");
        for f in &self.files {
            let _ = writeln!(y, "    - path: {}", quoted(&f.path));
            let _ = writeln!(
                y,
                "      starting_time:\n        nanoseconds_since_epoch: {}",
                f.starting_time_ns
            );
            let _ = writeln!(y, "      duration:\n        nanoseconds: {}", f.duration_ns);
            let _ = writeln!(y, "      message_count: {}", f.message_count);
        }
        if version == MetadataVersion::V9 {
            if self.custom_data.is_empty() {
                y.push_str("  custom_data: ~\n");
            } else {
                y.push_str("  custom_data:\n");
                for (k, v) in &self.custom_data {
                    let _ = writeln!(y, "    {}: {}", quoted(k), quoted(v));
                }
            }
            let _ = writeln!(y, "  ros_distro: {}", quoted(&self.ros_distro));
        }
        y
    }

    /// Parses `metadata.yaml` text; `path` names the file in errors.
    pub fn parse(text: &str, path: &str) -> Result<BagMetadata, BagError> {
        let bad = |what: String| BagError::Metadata {
            path: path.to_string(),
            what,
        };
        let docs = YamlLoader::load_from_str(text).map_err(|e| bad(e.to_string()))?;
        let root = docs
            .first()
            .map(|d| &d["rosbag2_bagfile_information"])
            .filter(|r| !r.is_badvalue())
            .ok_or_else(|| bad("no `rosbag2_bagfile_information` mapping".into()))?;
        let uint = |y: &Yaml, key: &str| -> Result<u64, BagError> {
            y.as_i64()
                .and_then(|v| u64::try_from(v).ok())
                .ok_or_else(|| bad(format!("`{key}` is not a non-negative integer")))
        };
        let string = |y: &Yaml| match y {
            Yaml::String(s) => s.clone(),
            Yaml::Integer(i) => i.to_string(),
            _ => String::new(),
        };
        let version = uint(&root["version"], "version")? as u32;
        if !(1..=9).contains(&version) {
            return Err(bad(format!(
                "version {version} is not a rosbag2 metadata version this reader knows (1–9)"
            )));
        }
        let storage_identifier = string(&root["storage_identifier"]);
        let mut topics = Vec::new();
        for (i, t) in root["topics_with_message_count"]
            .as_vec()
            .map(Vec::as_slice)
            .unwrap_or(&[])
            .iter()
            .enumerate()
        {
            let m = &t["topic_metadata"];
            let name = string(&m["name"]);
            let type_name = string(&m["type"]);
            if name.is_empty() || type_name.is_empty() {
                return Err(bad(format!(
                    "topics_with_message_count[{i}] has no topic name or type"
                )));
            }
            topics.push(TopicRecord {
                message_count: uint(
                    &t["message_count"],
                    &format!("topics_with_message_count[{i}].message_count"),
                )?,
                serialization_format: string(&m["serialization_format"]),
                offered_qos: OfferedQos::parse_list(&m["offered_qos_profiles"]),
                type_description_hash: string(&m["type_description_hash"]),
                name,
                type_name,
            });
        }
        let mut files = Vec::new();
        for (i, f) in root["files"]
            .as_vec()
            .map(Vec::as_slice)
            .unwrap_or(&[])
            .iter()
            .enumerate()
        {
            files.push(FileRecord {
                path: string(&f["path"]),
                starting_time_ns: uint(
                    &f["starting_time"]["nanoseconds_since_epoch"],
                    &format!("files[{i}].starting_time"),
                )?,
                duration_ns: uint(
                    &f["duration"]["nanoseconds"],
                    &format!("files[{i}].duration"),
                )?,
                message_count: uint(&f["message_count"], &format!("files[{i}].message_count"))?,
            });
        }
        let relative_file_paths: Vec<String> = root["relative_file_paths"]
            .as_vec()
            .map(|v| v.iter().map(string).collect())
            .unwrap_or_default();
        if relative_file_paths.is_empty() {
            return Err(bad("`relative_file_paths` lists no storage file".into()));
        }
        let custom_data = root["custom_data"]
            .as_hash()
            .map(|h| {
                h.iter()
                    .map(|(k, v)| (string(k), string(v)))
                    .collect::<BTreeMap<_, _>>()
            })
            .unwrap_or_default();
        Ok(BagMetadata {
            version,
            storage_identifier,
            duration_ns: uint(&root["duration"]["nanoseconds"], "duration.nanoseconds")?,
            starting_time_ns: uint(
                &root["starting_time"]["nanoseconds_since_epoch"],
                "starting_time.nanoseconds_since_epoch",
            )?,
            message_count: uint(&root["message_count"], "message_count")?,
            topics,
            compression_format: string(&root["compression_format"]),
            compression_mode: string(&root["compression_mode"]),
            relative_file_paths,
            files,
            custom_data,
            ros_distro: string(&root["ros_distro"]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> BagMetadata {
        BagMetadata {
            version: 9,
            storage_identifier: "mcap".into(),
            duration_ns: 400,
            starting_time_ns: 1_700_000_000_000_000_000,
            message_count: 3,
            topics: vec![TopicRecord {
                name: "/wind".into(),
                type_name: "turbine_msgs/msg/WindSample".into(),
                serialization_format: "cdr".into(),
                offered_qos: vec![OfferedQos {
                    depth: Some(48),
                    reliable: true,
                    transient_local: true,
                }],
                type_description_hash: String::new(),
                message_count: 3,
            }],
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: vec!["b_0.mcap".into()],
            files: vec![FileRecord {
                path: "b_0.mcap".into(),
                starting_time_ns: 1_700_000_000_000_000_000,
                duration_ns: 400,
                message_count: 3,
            }],
            custom_data: BTreeMap::from([("k".to_string(), "a \"b\"\nc".to_string())]),
            ros_distro: "jazzy".into(),
        }
    }

    #[test]
    fn v9_round_trip() {
        let m = sample();
        let text = m.to_yaml(MetadataVersion::V9);
        assert!(text.contains("          - history: keep_last\n            depth: 48\n"));
        assert_eq!(BagMetadata::parse(&text, "m.yaml").unwrap(), m);
    }

    #[test]
    fn v5_round_trip_with_qos_string() {
        let mut m = sample();
        let text = m.to_yaml(MetadataVersion::V5);
        assert!(text.contains("offered_qos_profiles: \"- history: 1\\n  depth: 48\\n"));
        assert!(!text.contains("custom_data"));
        m.version = 5;
        m.custom_data.clear();
        m.ros_distro.clear();
        assert_eq!(BagMetadata::parse(&text, "m.yaml").unwrap(), m);
    }

    #[test]
    fn reads_the_rosbags_reference_bag() {
        let text = include_str!("../tests/data/sample_bag/metadata.yaml");
        let m = BagMetadata::parse(text, "metadata.yaml").unwrap();
        assert_eq!(m.version, 9);
        assert_eq!(m.message_count, 10);
        assert_eq!(m.topics[1].type_name, "wind_turbine_msgs/msg/TurbineState");
        assert!(m.topics[1].type_description_hash.starts_with("RIHS01_3833"));
        assert_eq!(m.relative_file_paths, ["sample_bag.mcap"]);
    }

    #[test]
    fn a_qos_string_that_is_no_list_is_no_qos() {
        // Found by fuzz/fuzz_targets/bag.rs: a plain string parsed to itself and the parser
        // recursed until the stack overflowed.
        for s in ["abc", "'abc'", "\"- history: 1\"", "{}"] {
            assert_eq!(
                OfferedQos::parse_list(&Yaml::String(s.into())),
                Vec::new(),
                "{s}"
            );
        }
        let list = OfferedQos::parse_list(&Yaml::String("- history: 1\n  depth: 48\n".into()));
        assert_eq!(list.len(), 1);
    }

    #[test]
    fn bad_metadata_is_named() {
        for (text, what) in [
            ("a: [", "m.yaml"),
            ("x: 1\n", "rosbag2_bagfile_information"),
            (
                "rosbag2_bagfile_information:\n  version: 12\n",
                "version 12",
            ),
            (
                "rosbag2_bagfile_information:\n  version: 9\n  relative_file_paths: []\n",
                "relative_file_paths",
            ),
        ] {
            let e = BagMetadata::parse(text, "m.yaml").unwrap_err().to_string();
            assert!(e.contains(what), "{e}");
        }
    }
}
