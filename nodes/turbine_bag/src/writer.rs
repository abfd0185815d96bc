//! Writing a rosbag2 bag: `<dir>/metadata.yaml` + `<dir>/<dir name>_0.mcap` (MCAP profile `ros2`,
//! `ros2msg` schemas with their dependency blocks, `cdr` messages), as rosbag2 Jazzy writes it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::BagError;
use crate::metadata::{BagMetadata, FileRecord, MetadataVersion, OfferedQos, TopicRecord};

/// How to write a bag.
#[derive(Clone, Debug)]
pub struct BagOptions {
    /// `metadata.yaml` layout.
    pub version: MetadataVersion,
    /// `ros_distro` of the metadata and the MCAP `ROS_DISTRO` metadata.
    pub ros_distro: String,
    /// `custom_data` (version 9 only; version 5 has no such field).
    pub custom_data: BTreeMap<String, String>,
}

impl Default for BagOptions {
    fn default() -> Self {
        BagOptions {
            version: MetadataVersion::V9,
            ros_distro: "jazzy".into(),
            custom_data: BTreeMap::new(),
        }
    }
}

/// A topic added to a [`BagWriter`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TopicId(pub(crate) usize);

struct Topic {
    record: TopicRecord,
    channel: u16,
}

/// Writes one bag. Call [`BagWriter::finish`] at the end: only then are the MCAP summary and
/// `metadata.yaml` written (a bag without them is reported as interrupted by the reader).
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    /// `dir/file_name`, for error messages (kept: `write` must not build it per message).
    mcap_path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    options: BagOptions,
    topics: Vec<Topic>,
    schemas: BTreeMap<String, u16>,
    first_ns: Option<u64>,
    last_ns: u64,
    count: u64,
    /// The custom data as written at the start (the end writes what changed since).
    written_custom: BTreeMap<String, String>,
}

/// Name of the MCAP metadata record our writer puts first: the bag's `metadata_version` and
/// `ros_distro`, for rebuilding `metadata.yaml` of a bag that was never finished.
pub const WRITER_RECORD: &str = "turbine_bag";

impl BagWriter {
    /// Creates the bag directory `dir` (which must not exist, or be empty, as `ros2 bag record`
    /// insists) and its MCAP file.
    pub fn create(dir: &Path, options: BagOptions) -> Result<BagWriter, BagError> {
        let io = |e: std::io::Error| BagError::Io {
            path: dir.display().to_string(),
            message: e.to_string(),
        };
        if dir.exists() {
            let empty = std::fs::read_dir(dir).map_err(io)?.next().is_none();
            if !empty {
                return Err(BagError::Exists(dir.display().to_string()));
            }
        } else {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let stem = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .filter(|n| !n.is_empty() && n != "." && n != "..")
            .unwrap_or_else(|| "bag".into());
        let file_name = format!("{stem}_0.mcap");
        let path = dir.join(&file_name);
        let file = File::create(&path).map_err(|e| BagError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let mut mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("turbine_bag ", env!("CARGO_PKG_VERSION")))
            .compression(None)
            // Each chunk is written whole when it is full (not streamed with its header patched
            // at the end): a recording cut off mid-chunk leaves only complete chunks before
            // the torn tail, for `turbine bag reindex`.
            .disable_seeking(true)
            .create(BufWriter::new(file))
            .map_err(|e| BagError::mcap(&path, e))?;
        // Written first, so that a recording cut off before `finish` (SIGKILL, power loss) keeps
        // what `turbine bag reindex` needs to rebuild the bag: its layout and its custom data.
        mcap.write_metadata(&mcap::records::Metadata {
            name: WRITER_RECORD.into(),
            metadata: BTreeMap::from([
                (
                    "metadata_version".to_string(),
                    options.version.number().to_string(),
                ),
                ("ros_distro".to_string(), options.ros_distro.clone()),
            ]),
        })
        .map_err(|e| BagError::mcap(&path, e))?;
        if !options.custom_data.is_empty() {
            mcap.write_metadata(&mcap::records::Metadata {
                name: crate::recorded::CUSTOM_RECORD.into(),
                metadata: options.custom_data.clone(),
            })
            .map_err(|e| BagError::mcap(&path, e))?;
        }
        let written_custom = options.custom_data.clone();
        Ok(BagWriter {
            dir: dir.to_path_buf(),
            file_name,
            mcap_path: path,
            mcap,
            options,
            topics: Vec::new(),
            schemas: BTreeMap::new(),
            first_ns: None,
            last_ns: 0,
            count: 0,
            written_custom,
        })
    }

    /// Sets a `custom_data` entry (in `metadata.yaml` and in the MCAP custom record written by
    /// [`BagWriter::finish`]).
    pub fn set_custom(&mut self, key: &str, value: &str) {
        self.options
            .custom_data
            .insert(key.to_string(), value.to_string());
    }

    /// Adds topic `name` of type `type_name` (`pkg/msg/Type`) whose `ros2msg` schema is `schema`
    /// (definition + dependency blocks) and whose publishers offered `qos`.
    pub fn add_topic(
        &mut self,
        name: &str,
        type_name: &str,
        schema: &str,
        qos: &[OfferedQos],
    ) -> Result<TopicId, BagError> {
        if let Some(i) = self.topics.iter().position(|t| t.record.name == name) {
            if self.topics[i].record.type_name != type_name {
                return Err(BagError::TopicType {
                    topic: name.into(),
                    recorded: self.topics[i].record.type_name.clone(),
                    offered: type_name.into(),
                });
            }
            return Ok(TopicId(i));
        }
        let schema_id = match self.schemas.get(type_name) {
            Some(&id) => id,
            None => {
                let id = self
                    .mcap
                    .add_schema(type_name, "ros2msg", schema.as_bytes())
                    .map_err(|e| BagError::mcap(&self.mcap_path, e))?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let metadata = BTreeMap::from([(
            "offered_qos_profiles".to_string(),
            OfferedQos::list_yaml(qos, self.options.version),
        )]);
        let channel = self
            .mcap
            .add_channel(schema_id, name, "cdr", &metadata)
            .map_err(|e| BagError::mcap(&self.mcap_path, e))?;
        self.topics.push(Topic {
            record: TopicRecord {
                name: name.into(),
                type_name: type_name.into(),
                serialization_format: "cdr".into(),
                offered_qos: qos.to_vec(),
                type_description_hash: String::new(),
                message_count: 0,
            },
            channel,
        });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// Writes one message: CDR bytes with encapsulation header, received at `log_time_ns` and
    /// sent at `publish_time_ns` (ns since the epoch).
    pub fn write(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        publish_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        let t = self
            .topics
            .get_mut(topic.0)
            .ok_or(BagError::UnknownTopicId)?;
        self.mcap
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: t.channel,
                    sequence: 0,
                    log_time: log_time_ns,
                    publish_time: publish_time_ns,
                },
                cdr,
            )
            .map_err(|e| BagError::mcap(&self.mcap_path, e))?;
        t.record.message_count += 1;
        self.count += 1;
        self.first_ns = Some(self.first_ns.map_or(log_time_ns, |f| f.min(log_time_ns)));
        self.last_ns = self.last_ns.max(log_time_ns);
        Ok(())
    }

    /// Messages written so far on `topic`.
    pub fn count(&self, topic: TopicId) -> u64 {
        self.topics
            .get(topic.0)
            .map_or(0, |t| t.record.message_count)
    }

    /// The metadata as it stands.
    pub fn metadata(&self) -> BagMetadata {
        let start = self.first_ns.unwrap_or(0);
        let duration = self.last_ns.saturating_sub(start);
        BagMetadata {
            version: self.options.version.number(),
            storage_identifier: "mcap".into(),
            duration_ns: duration,
            starting_time_ns: start,
            message_count: self.count,
            topics: self.topics.iter().map(|t| t.record.clone()).collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: vec![self.file_name.clone()],
            files: vec![FileRecord {
                path: self.file_name.clone(),
                starting_time_ns: start,
                duration_ns: duration,
                message_count: self.count,
            }],
            custom_data: self.options.custom_data.clone(),
            ros_distro: self.options.ros_distro.clone(),
        }
    }

    /// Finishes the MCAP file (metadata record `rosbag2`, summary, footer) and writes
    /// `metadata.yaml`. Returns the metadata.
    pub fn finish(mut self) -> Result<BagMetadata, BagError> {
        let meta = self.metadata();
        let text = meta.to_yaml(self.options.version);
        self.mcap
            .write_metadata(&rosbag2_record(&meta, self.options.version))
            .map_err(|e| BagError::mcap(&self.mcap_path, e))?;
        // Custom data also as an MCAP record of its own (metadata version 5 has no field for
        // it): what was set since the start, in a record of the same name (readers merge them).
        let changed: BTreeMap<String, String> = self
            .options
            .custom_data
            .iter()
            .filter(|(k, v)| self.written_custom.get(*k) != Some(*v))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        if !changed.is_empty() {
            self.mcap
                .write_metadata(&mcap::records::Metadata {
                    name: crate::recorded::CUSTOM_RECORD.into(),
                    metadata: changed,
                })
                .map_err(|e| BagError::mcap(&self.mcap_path, e))?;
        }
        self.mcap
            .finish()
            .map_err(|e| BagError::mcap(&self.mcap_path, e))?;
        let yaml_path = self.dir.join("metadata.yaml");
        std::fs::write(&yaml_path, text).map_err(|e| BagError::Io {
            path: yaml_path.display().to_string(),
            message: e.to_string(),
        })?;
        Ok(meta)
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// The MCAP metadata record `rosbag2` that rosbag2_storage_mcap writes: the bag's metadata
/// (without its top-level key) and the ROS distribution.
pub(crate) fn rosbag2_record(
    meta: &BagMetadata,
    version: MetadataVersion,
) -> mcap::records::Metadata {
    let inner: String = meta
        .to_yaml(version)
        .lines()
        .skip(1)
        .map(|l| format!("{}\n", l.strip_prefix("  ").unwrap_or(l)))
        .collect();
    mcap::records::Metadata {
        name: "rosbag2".into(),
        metadata: BTreeMap::from([
            ("serialized_metadata".to_string(), inner),
            ("ROS_DISTRO".to_string(), meta.ros_distro.clone()),
        ]),
    }
}
