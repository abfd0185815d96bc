//! rosbag2 bags without ROS: a writer (`metadata.yaml` version 9 or 5 + one MCAP file, profile
//! `ros2`, `ros2msg` schemas, `cdr` messages), a reader for bags of any rosbag2-compatible writer,
//! and the study recomputed from a recorded run (Table II, time series, CSV).
//!
//! No DDS here: the recorder node feeds [`BagWriter`] with what it receives.

pub mod metadata;
pub mod reader;
pub mod recorded;
pub mod reindex;
pub mod threaded;
pub mod writer;

use std::path::Path;

pub use metadata::{BagMetadata, MetadataVersion, OfferedQos, TopicRecord};
pub use reader::{Bag, BagMessage};
pub use recorded::{RecordedRun, custom_keys};
pub use reindex::{Reindexed, reindex};
pub use threaded::BagThread;
pub use writer::{BagOptions, BagWriter, TopicId};

/// What can go wrong with a bag.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The system's message.
        message: String,
    },
    /// The MCAP storage is malformed or truncated.
    #[error("{path}: not a readable MCAP file ({message}); truncated or not an MCAP bag?")]
    Mcap {
        /// The file.
        path: String,
        /// The MCAP library's message.
        message: String,
    },
    /// The MCAP file has no summary: its writer never finished.
    #[error(
        "{0}: the MCAP file has no summary section: its recording was interrupted or the file is truncated"
    )]
    Unfinished(String),
    /// A directory without `metadata.yaml`.
    #[error(
        "{0}: no metadata.yaml: not a rosbag2 bag directory, or its recording was interrupted before it finished"
    )]
    NoMetadata(String),
    /// `metadata.yaml` is malformed.
    #[error("{path}: {what}")]
    Metadata {
        /// The file.
        path: String,
        /// What is wrong.
        what: String,
    },
    /// A storage other than MCAP.
    #[error(
        "{path}: storage `{storage}` is not supported, only mcap (convert with `rosbags-convert --dst-storage mcap`)"
    )]
    Storage {
        /// The bag.
        path: String,
        /// The storage identifier.
        storage: String,
    },
    /// The target directory of a new bag is not empty.
    #[error("{0} exists and is not empty: choose a new bag directory")]
    Exists(String),
    /// The same topic added with two types.
    #[error("topic {topic} is recorded as {recorded} but now offered as {offered}")]
    TopicType {
        /// The topic.
        topic: String,
        /// Type already in the bag.
        recorded: String,
        /// The other type.
        offered: String,
    },
    /// A [`TopicId`] of another writer.
    #[error("unknown topic id")]
    UnknownTopicId,
    /// The storage holds a topic the metadata does not list.
    #[error("{path}: messages on topic {topic}, which metadata.yaml does not list")]
    UnlistedTopic {
        /// The storage file.
        path: String,
        /// The topic.
        topic: String,
    },
    /// Message counts disagree with the metadata.
    #[error(
        "{path}: metadata.yaml lists {listed} messages on {topic}, the storage holds {found} (truncated bag?)"
    )]
    CountMismatch {
        /// The bag.
        path: String,
        /// The topic.
        topic: String,
        /// Count in metadata.yaml.
        listed: u64,
        /// Count in the storage.
        found: u64,
    },
    /// A message does not decode as its type.
    #[error("{topic}, message {index}: {source}")]
    Decode {
        /// The topic.
        topic: String,
        /// 0-based index of the message on its topic.
        index: u64,
        /// The decoder's finding.
        source: turbine_interfaces::cdr::CdrError,
    },
    /// The bag's schema of a type differs from the one this build knows.
    #[error("topic {topic}: the bag's {type_name} has fields [{bag}], this build knows [{ours}]")]
    Schema {
        /// The topic.
        topic: String,
        /// The type.
        type_name: String,
        /// Fields per the bag.
        bag: String,
        /// Fields per our .msg files.
        ours: String,
    },
    /// The recorded run is not a complete study.
    #[error("{path}: {what}")]
    Run {
        /// The bag.
        path: String,
        /// What is missing or inconsistent.
        what: String,
    },
}

impl BagError {
    fn mcap(path: &Path, e: mcap::McapError) -> BagError {
        BagError::Mcap {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}

#[cfg(test)]
mod tests;
