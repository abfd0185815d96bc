//! Rebuilding a bag whose recorder never finished it (SIGKILL, power loss, a full disk), like
//! `ros2 bag reindex`: every complete record of its MCAP files is read front to back, a file
//! without its summary is rewritten with one (messages in their order, schemas, channels and
//! metadata records as they were), and `metadata.yaml` is generated from what is there.
//!
//! What a cut-off file loses is its torn tail: the records after the last complete one (with our
//! writer, the messages of the chunk it was filling). A finished file is read, never rewritten.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::BagError;
use crate::metadata::{BagMetadata, FileRecord, MetadataVersion, OfferedQos, TopicRecord};
use crate::reader::guarded;
use crate::recorded::{CUSTOM_RECORD, custom_keys};
use crate::writer::WRITER_RECORD;

/// What [`reindex`] did.
#[derive(Clone, Debug)]
pub struct Reindexed {
    /// The regenerated metadata (also written to `metadata.yaml`).
    pub metadata: BagMetadata,
    /// Per storage file that had no summary: its name and why reading it stopped where it did
    /// (the torn tail), or `None` when every byte was a complete record.
    pub rewritten: Vec<(String, Option<String>)>,
}

/// One storage file as read from its records.
struct Salvaged {
    name: String,
    profile: String,
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    channels: BTreeMap<u16, mcap::records::Channel>,
    /// (header, data) in file order.
    messages: Vec<(mcap::records::MessageHeader, Vec<u8>)>,
    records: Vec<mcap::records::Metadata>,
    /// Whether the file ends with its summary and footer.
    finished: bool,
    /// Why the scan stopped before the end, for a torn file.
    torn: Option<String>,
}

/// Reindexes the bag directory `dir`: see the module documentation. `version` chooses the
/// `metadata.yaml` layout; `None`: as the bag's writer recorded it (our writer's first record),
/// else as the old `metadata.yaml` says, else version 9.
pub fn reindex(dir: &Path, version: Option<MetadataVersion>) -> Result<Reindexed, BagError> {
    let shown = dir.display().to_string();
    let io = |path: &Path, e: std::io::Error| BagError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    if !dir.is_dir() {
        return Err(BagError::Io {
            path: shown,
            message: "not a bag directory".into(),
        });
    }
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| io(dir, e))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".mcap"))
        .collect();
    // rosbag2 numbers its split files `<name>_<n>.mcap`: in their order, not the alphabet's.
    names.sort_by_key(|n| (split_index(n), n.clone()));
    if names.is_empty() {
        return Err(BagError::Run {
            path: shown,
            what: "no .mcap file in it: nothing to reindex (only MCAP storage is supported)".into(),
        });
    }
    // The old metadata, where it is still readable, fills what the files do not say.
    let yaml = dir.join("metadata.yaml");
    let old = std::fs::read_to_string(&yaml)
        .ok()
        .and_then(|t| BagMetadata::parse(&t, &yaml.display().to_string()).ok());

    let mut files = Vec::new();
    for name in &names {
        let path = dir.join(name);
        let bytes = std::fs::read(&path).map_err(|e| io(&path, e))?;
        files.push(guarded(&path, || salvage(&path, name, &bytes))?);
    }

    let writer_record = files
        .iter()
        .flat_map(|f| &f.records)
        .find(|r| r.name == WRITER_RECORD)
        .map(|r| r.metadata.clone())
        .unwrap_or_default();
    let version = version
        .or_else(|| {
            writer_record
                .get("metadata_version")
                .and_then(|v| v.parse().ok())
                .and_then(MetadataVersion::from_number)
        })
        .or_else(|| {
            old.as_ref()
                .and_then(|m| MetadataVersion::from_number(m.version))
        })
        .unwrap_or(MetadataVersion::V9);
    let ros_distro = writer_record
        .get("ros_distro")
        .cloned()
        .or_else(|| {
            files
                .iter()
                .flat_map(|f| &f.records)
                .find(|r| r.name == "rosbag2")
                .and_then(|r| r.metadata.get("ROS_DISTRO").cloned())
        })
        .or_else(|| old.as_ref().map(|m| m.ros_distro.clone()))
        .unwrap_or_default();
    let mut custom_data = old
        .as_ref()
        .map(|m| m.custom_data.clone())
        .unwrap_or_default();
    for r in files.iter().flat_map(|f| &f.records) {
        if r.name == CUSTOM_RECORD {
            custom_data.extend(r.metadata.clone());
        }
    }
    let cut_off: Vec<&Salvaged> = files.iter().filter(|f| !f.finished).collect();
    let ours = files
        .iter()
        .flat_map(|f| &f.records)
        .any(|r| r.name == WRITER_RECORD || r.name == CUSTOM_RECORD);
    if ours && !cut_off.is_empty() {
        let kept: usize = cut_off.iter().map(|f| f.messages.len()).sum();
        custom_data.insert(
            custom_keys::ENDED.into(),
            format!(
                "cut off before the recorder finished the bag; {kept} messages recovered by turbine bag reindex"
            ),
        );
    }

    let metadata = metadata_of(dir, &files, version, ros_distro, custom_data, old.as_ref())?;
    let mut rewritten = Vec::new();
    for f in &cut_off {
        let path = dir.join(&f.name);
        rewrite(&path, f, &metadata, version)?;
        rewritten.push((f.name.clone(), f.torn.clone()));
    }
    let tmp = dir.join("metadata.yaml.reindexing");
    std::fs::write(&tmp, metadata.to_yaml(version)).map_err(|e| io(&tmp, e))?;
    std::fs::rename(&tmp, &yaml).map_err(|e| io(&yaml, e))?;
    Ok(Reindexed {
        metadata,
        rewritten,
    })
}

/// `n` of `<name>_<n>.mcap`.
fn split_index(name: &str) -> u64 {
    name.trim_end_matches(".mcap")
        .rsplit_once('_')
        .and_then(|(_, n)| n.parse().ok())
        .unwrap_or(0)
}

/// Every complete record of one MCAP file, front to back; a torn record ends the scan.
fn salvage(path: &Path, name: &str, bytes: &[u8]) -> Result<Salvaged, BagError> {
    let mcap_err = |e: mcap::McapError| BagError::Mcap {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let finished = intact(bytes);
    let mut out = Salvaged {
        name: name.to_string(),
        profile: String::new(),
        schemas: BTreeMap::new(),
        channels: BTreeMap::new(),
        messages: Vec::new(),
        records: Vec::new(),
        finished,
        torn: None,
    };
    let mut reader = mcap::read::LinearReader::new_with_options(
        bytes,
        mcap::read::Options::IgnoreEndMagic.into(),
    )
    .map_err(mcap_err)?;
    let mut first = true;
    loop {
        let record = match reader.next() {
            None => break,
            Some(Ok(r)) => r,
            // Not even a header: this is no MCAP file, not a torn one.
            Some(Err(e)) if first => return Err(mcap_err(e)),
            Some(Err(e)) => {
                out.torn = Some(e.to_string());
                break;
            }
        };
        first = false;
        match record {
            mcap::records::Record::Chunk { header, data } => {
                let inner = mcap::read::ChunkReader::new(header, &data).map_err(mcap_err)?;
                for r in inner {
                    match r {
                        Ok(r) => take(&mut out, r),
                        Err(e) => {
                            out.torn = Some(format!("in a chunk: {e}"));
                            break;
                        }
                    }
                }
                if out.torn.is_some() {
                    break;
                }
            }
            // The summary repeats what the data section said.
            mcap::records::Record::DataEnd(_) => break,
            r => take(&mut out, r),
        }
    }
    if finished {
        // Only a cut-off file's tail is torn; a finished one must read to its end.
        if let Some(why) = out.torn.take() {
            return Err(BagError::Mcap {
                path: path.display().to_string(),
                message: why,
            });
        }
    }
    Ok(out)
}

/// Whether a file reads whole as `Bag::open` reads it: a summary whose metadata indexes point at
/// metadata records, and every message on a known channel. Anything less is rewritten.
fn intact(bytes: &[u8]) -> bool {
    let Ok(Some(summary)) = mcap::read::Summary::read(bytes) else {
        return false;
    };
    summary
        .metadata_indexes
        .iter()
        .all(|i| mcap::read::metadata(bytes, i).is_ok())
        && mcap::MessageStream::new(bytes).is_ok_and(|mut m| m.all(|m| m.is_ok()))
}

/// Keeps one record of the data section.
fn take(out: &mut Salvaged, record: mcap::records::Record<'_>) {
    use mcap::records::Record;
    match record {
        Record::Header(h) => out.profile = h.profile,
        Record::Schema { header, data } => {
            out.schemas.entry(header.id).or_insert((
                header.name,
                header.encoding,
                data.into_owned(),
            ));
        }
        Record::Channel(c) => {
            out.channels.entry(c.id).or_insert(c);
        }
        Record::Message { header, data } => out.messages.push((header, data.into_owned())),
        Record::Metadata(m) => out.records.push(m),
        _ => {}
    }
}

/// `metadata.yaml` of the salvaged files: one topic per channel topic, counts and times from the
/// messages that are there.
fn metadata_of(
    dir: &Path,
    files: &[Salvaged],
    version: MetadataVersion,
    ros_distro: String,
    custom_data: BTreeMap<String, String>,
    old: Option<&BagMetadata>,
) -> Result<BagMetadata, BagError> {
    let mut topics: Vec<TopicRecord> = Vec::new();
    let mut file_records = Vec::new();
    for f in files {
        let (mut first, mut last) = (u64::MAX, 0u64);
        let mut per_channel: BTreeMap<u16, u64> = BTreeMap::new();
        for (i, (h, _)) in f.messages.iter().enumerate() {
            if !f.channels.contains_key(&h.channel_id) {
                return Err(BagError::Run {
                    path: dir.join(&f.name).display().to_string(),
                    what: format!(
                        "message {i} is on channel {}, which the file never defines: not a rosbag2 recording",
                        h.channel_id
                    ),
                });
            }
            // rosbag2 keeps times as int64 nanoseconds.
            if h.log_time > i64::MAX as u64 {
                return Err(BagError::Run {
                    path: dir.join(&f.name).display().to_string(),
                    what: format!(
                        "message {i} has log time {} ns, beyond what metadata.yaml holds (int64 ns)",
                        h.log_time
                    ),
                });
            }
            *per_channel.entry(h.channel_id).or_default() += 1;
            first = first.min(h.log_time);
            last = last.max(h.log_time);
        }
        for c in f.channels.values() {
            let not_rosbag2 = |what: String| BagError::Run {
                path: dir.join(&f.name).display().to_string(),
                what: format!("channel {} {what}: not a rosbag2 recording", c.id),
            };
            let type_name = f
                .schemas
                .get(&c.schema_id)
                .map(|s| s.0.clone())
                .unwrap_or_default();
            if c.topic.is_empty() || type_name.is_empty() {
                return Err(not_rosbag2(format!(
                    "(`{}`) has no topic name or no schema",
                    c.topic
                )));
            }
            let count = per_channel.get(&c.id).copied().unwrap_or(0);
            match topics.iter_mut().find(|t| t.name == c.topic) {
                Some(t) if t.type_name != type_name => {
                    return Err(not_rosbag2(format!(
                        "gives topic {} the type {type_name}, another channel {}",
                        c.topic, t.type_name
                    )));
                }
                Some(t) => t.message_count += count,
                None => topics.push(TopicRecord {
                    name: c.topic.clone(),
                    type_name,
                    serialization_format: c.message_encoding.clone(),
                    offered_qos: c
                        .metadata
                        .get("offered_qos_profiles")
                        .map(|q| OfferedQos::parse_list(&yaml_rust2::Yaml::String(q.clone())))
                        .unwrap_or_default(),
                    type_description_hash: old
                        .and_then(|m| m.topics.iter().find(|t| t.name == c.topic))
                        .map(|t| t.type_description_hash.clone())
                        .unwrap_or_default(),
                    message_count: count,
                }),
            }
        }
        let first = if first == u64::MAX { 0 } else { first };
        file_records.push(FileRecord {
            path: f.name.clone(),
            starting_time_ns: first,
            duration_ns: last.saturating_sub(first),
            message_count: f.messages.len() as u64,
        });
    }
    let start = file_records
        .iter()
        .filter(|f| f.message_count > 0)
        .map(|f| f.starting_time_ns)
        .min()
        .unwrap_or(0);
    let end = file_records
        .iter()
        .filter(|f| f.message_count > 0)
        .map(|f| f.starting_time_ns + f.duration_ns)
        .max()
        .unwrap_or(0);
    Ok(BagMetadata {
        version: version.number(),
        storage_identifier: "mcap".into(),
        duration_ns: end.saturating_sub(start),
        starting_time_ns: start,
        message_count: file_records.iter().map(|f| f.message_count).sum(),
        topics,
        compression_format: String::new(),
        compression_mode: String::new(),
        relative_file_paths: file_records.iter().map(|f| f.path.clone()).collect(),
        files: file_records,
        custom_data,
        ros_distro,
    })
}

/// Writes a cut-off file again, whole: its records in their order, then the bag's metadata
/// records and a summary. Through a temporary file: a reindex cut off in turn loses nothing.
fn rewrite(
    path: &Path,
    f: &Salvaged,
    metadata: &BagMetadata,
    version: MetadataVersion,
) -> Result<(), BagError> {
    let tmp = PathBuf::from(format!("{}.reindexing", path.display()));
    let mcap_err = |e: mcap::McapError| BagError::Mcap {
        path: tmp.display().to_string(),
        message: e.to_string(),
    };
    let file = File::create(&tmp).map_err(|e| BagError::Io {
        path: tmp.display().to_string(),
        message: e.to_string(),
    })?;
    let mut w = mcap::WriteOptions::new()
        .profile(f.profile.clone())
        .library(concat!(
            "turbine_bag ",
            env!("CARGO_PKG_VERSION"),
            " reindex"
        ))
        .compression(None)
        .create(BufWriter::new(file))
        .map_err(mcap_err)?;
    for (id, (name, encoding, data)) in &f.schemas {
        w.add_schema_with_id(*id, name, encoding, data)
            .map_err(mcap_err)?;
    }
    for c in f.channels.values() {
        w.add_channel_with_id(
            c.id,
            c.schema_id,
            &c.topic,
            &c.message_encoding,
            &c.metadata,
        )
        .map_err(mcap_err)?;
    }
    for (header, data) in &f.messages {
        w.write_to_known_channel(header, data).map_err(mcap_err)?;
    }
    // The records as they were, but the custom data as it is now (with how the recording
    // ended) and rosbag2's copy of the metadata.
    for r in f.records.iter().filter(|r| r.name != CUSTOM_RECORD) {
        w.write_metadata(r).map_err(mcap_err)?;
    }
    if f.records.iter().any(|r| r.name == CUSTOM_RECORD) {
        w.write_metadata(&mcap::records::Metadata {
            name: CUSTOM_RECORD.into(),
            metadata: metadata.custom_data.clone(),
        })
        .map_err(mcap_err)?;
    }
    if !f.records.iter().any(|r| r.name == "rosbag2") {
        w.write_metadata(&crate::writer::rosbag2_record(metadata, version))
            .map_err(mcap_err)?;
    }
    w.finish().map_err(mcap_err)?;
    drop(w);
    std::fs::rename(&tmp, path).map_err(|e| BagError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}
