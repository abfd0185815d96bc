//! Reading a rosbag2 bag with MCAP storage: ours, or one written by rosbag2 or `rosbags`. A bag is
//! a directory with `metadata.yaml`, or a single `.mcap` file (its topics then come from the MCAP
//! channels). Message counts are checked against the metadata, so a truncated or unfinished bag is
//! an error, not a silently shorter run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::BagError;
use crate::metadata::{BagMetadata, OfferedQos, TopicRecord};

/// One message of a bag, borrowed from the storage file.
#[derive(Clone, Copy, Debug)]
pub struct BagMessage<'a> {
    /// The topic.
    pub topic: &'a str,
    /// `pkg/msg/Type` (the channel's schema name).
    pub type_name: &'a str,
    /// Receive time [ns since the epoch].
    pub log_time_ns: u64,
    /// Send time [ns since the epoch] (0 when the writer did not know it).
    pub publish_time_ns: u64,
    /// CDR bytes with encapsulation header.
    pub data: &'a [u8],
}

/// An opened bag.
#[derive(Clone, Debug)]
pub struct Bag {
    path: PathBuf,
    metadata: BagMetadata,
    /// The storage files with their content, read once at opening.
    files: Vec<(PathBuf, Vec<u8>)>,
    /// Schema text per type name, from the storage.
    schemas: BTreeMap<String, String>,
    /// MCAP metadata records (name → key → value).
    records: BTreeMap<String, BTreeMap<String, String>>,
}

fn read_file(path: &Path) -> Result<Vec<u8>, BagError> {
    std::fs::read(path).map_err(|e| BagError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Runs a call into the mcap crate, turning a panic of it into an error naming the file: mcap
/// 0.26.0 overflows on hostile record lengths (`attempt to add with overflow` in
/// `sans_io/linear_reader.rs`, found by `fuzz/fuzz_targets/bag.rs`), and a bag from outside must
/// not end the program.
pub(crate) fn guarded<T>(
    path: &Path,
    f: impl FnOnce() -> Result<T, BagError>,
) -> Result<T, BagError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|panic| {
        let why = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no reason given".into());
        Err(BagError::Mcap {
            path: path.display().to_string(),
            message: format!("the MCAP reader failed on this file ({why})"),
        })
    })
}

/// Every message of an MCAP file, in storage order, through [`guarded`].
fn each_message(
    path: &Path,
    bytes: &[u8],
    mut f: impl FnMut(mcap::Message<'_>) -> Result<(), BagError>,
) -> Result<(), BagError> {
    let mut stream = guarded(path, || {
        mcap::MessageStream::new(bytes).map_err(|e| BagError::mcap(path, e))
    })?;
    while let Some(m) = guarded(path, || Ok(stream.next()))? {
        f(m.map_err(|e| BagError::mcap(path, e))?)?;
    }
    Ok(())
}

impl Bag {
    /// Opens the bag at `path` (a bag directory or an `.mcap` file).
    pub fn open(path: &Path) -> Result<Bag, BagError> {
        let shown = path.display().to_string();
        if !path.exists() {
            return Err(BagError::Io {
                path: shown,
                message: "no such file or directory".into(),
            });
        }
        let (metadata, files) = if path.is_dir() {
            let yaml = path.join("metadata.yaml");
            if !yaml.exists() {
                return Err(BagError::NoMetadata(shown));
            }
            let text = std::fs::read_to_string(&yaml).map_err(|e| BagError::Io {
                path: yaml.display().to_string(),
                message: e.to_string(),
            })?;
            let m = BagMetadata::parse(&text, &yaml.display().to_string())?;
            if m.storage_identifier != "mcap" {
                return Err(BagError::Storage {
                    path: shown,
                    storage: m.storage_identifier.clone(),
                });
            }
            let files = m.relative_file_paths.iter().map(|f| path.join(f)).collect();
            (Some(m), files)
        } else {
            (None, vec![path.to_path_buf()])
        };
        let mut schemas = BTreeMap::new();
        let mut records = BTreeMap::new();
        let mut channels: BTreeMap<String, (String, Vec<OfferedQos>)> = BTreeMap::new();
        let files = files
            .into_iter()
            .map(|f| read_file(&f).map(|bytes| (f, bytes)))
            .collect::<Result<Vec<_>, _>>()?;
        for (f, bytes) in &files {
            let summary = guarded(f, || {
                mcap::read::Summary::read(bytes).map_err(|e| BagError::mcap(f, e))
            })?
            .ok_or_else(|| BagError::Unfinished(f.display().to_string()))?;
            for s in summary.schemas.values() {
                schemas.insert(
                    s.name.clone(),
                    String::from_utf8_lossy(&s.data).into_owned(),
                );
            }
            for c in summary.channels.values() {
                let ty = c
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default();
                let qos = c
                    .metadata
                    .get("offered_qos_profiles")
                    .map(|q| OfferedQos::parse_list(&yaml_rust2::Yaml::String(q.clone())))
                    .unwrap_or_default();
                channels.insert(c.topic.clone(), (ty, qos));
            }
            for index in &summary.metadata_indexes {
                let m = guarded(f, || {
                    mcap::read::metadata(bytes, index).map_err(|e| BagError::mcap(f, e))
                })?;
                // Records of one name add up, later values winning (our writer puts the custom
                // data first and what changed at the end).
                records
                    .entry(m.name)
                    .or_insert_with(BTreeMap::new)
                    .extend(m.metadata);
            }
        }
        let metadata = match metadata {
            Some(m) => m,
            None => {
                // A bare MCAP file: the topics are its channels; counts from a full pass.
                let mut counts: BTreeMap<String, u64> = BTreeMap::new();
                let bytes = &files[0].1;
                let (mut first, mut last) = (u64::MAX, 0u64);
                each_message(path, bytes, |m| {
                    *counts.entry(m.channel.topic.clone()).or_default() += 1;
                    first = first.min(m.log_time);
                    last = last.max(m.log_time);
                    Ok(())
                })?;
                let first = if first == u64::MAX { 0 } else { first };
                BagMetadata {
                    version: 9,
                    storage_identifier: "mcap".into(),
                    duration_ns: last.saturating_sub(first),
                    starting_time_ns: first,
                    message_count: counts.values().sum(),
                    topics: channels
                        .iter()
                        .map(|(name, (ty, qos))| TopicRecord {
                            name: name.clone(),
                            type_name: ty.clone(),
                            serialization_format: "cdr".into(),
                            offered_qos: qos.clone(),
                            type_description_hash: String::new(),
                            message_count: counts.get(name).copied().unwrap_or(0),
                        })
                        .collect(),
                    compression_format: String::new(),
                    compression_mode: String::new(),
                    relative_file_paths: vec![shown.clone()],
                    files: Vec::new(),
                    custom_data: records
                        .get(crate::recorded::CUSTOM_RECORD)
                        .cloned()
                        .unwrap_or_default(),
                    ros_distro: records
                        .get("rosbag2")
                        .and_then(|r| r.get("ROS_DISTRO"))
                        .cloned()
                        .unwrap_or_default(),
                }
            }
        };
        Ok(Bag {
            path: path.to_path_buf(),
            metadata,
            files,
            schemas,
            records,
        })
    }

    /// The bag's path as given.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Its metadata.
    pub fn metadata(&self) -> &BagMetadata {
        &self.metadata
    }

    /// The `ros2msg` schema text stored for `type_name`.
    pub fn schema(&self, type_name: &str) -> Option<&str> {
        self.schemas.get(type_name).map(String::as_str)
    }

    /// Custom data: `metadata.yaml`'s `custom_data`, or else the MCAP metadata record
    /// `turbine_gamma` (Humble's metadata version 5 has no custom data).
    pub fn custom_data(&self, key: &str) -> Option<&str> {
        self.metadata
            .custom_data
            .get(key)
            .or_else(|| {
                self.records
                    .get(crate::recorded::CUSTOM_RECORD)
                    .and_then(|r| r.get(key))
            })
            .map(String::as_str)
    }

    /// Topics of type `type_name`.
    pub fn topics_of_type(&self, type_name: &str) -> Vec<&TopicRecord> {
        self.metadata
            .topics
            .iter()
            .filter(|t| t.type_name == type_name)
            .collect()
    }

    /// Calls `f` with every message, in storage order (log time for our bags), then checks that
    /// each topic held as many messages as the metadata says.
    pub fn for_each<F>(&self, mut f: F) -> Result<(), BagError>
    where
        F: FnMut(&BagMessage<'_>) -> Result<(), BagError>,
    {
        let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
        for (file, bytes) in &self.files {
            each_message(file, bytes, |m| {
                let Some(topic) = self
                    .metadata
                    .topics
                    .iter()
                    .find(|t| t.name == m.channel.topic)
                else {
                    return Err(BagError::UnlistedTopic {
                        path: file.display().to_string(),
                        topic: m.channel.topic.clone(),
                    });
                };
                *counts.entry(topic.name.as_str()).or_default() += 1;
                f(&BagMessage {
                    topic: &topic.name,
                    type_name: &topic.type_name,
                    log_time_ns: m.log_time,
                    publish_time_ns: m.publish_time,
                    data: &m.data,
                })
            })?;
        }
        for t in &self.metadata.topics {
            let found = counts.get(t.name.as_str()).copied().unwrap_or(0);
            if found != t.message_count {
                return Err(BagError::CountMismatch {
                    path: self.path.display().to_string(),
                    topic: t.name.clone(),
                    listed: t.message_count,
                    found,
                });
            }
        }
        Ok(())
    }
}
