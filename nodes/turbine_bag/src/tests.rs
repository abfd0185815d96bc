//! Writer ↔ reader round trips, the rosbags reference bag, and broken bags.

use std::path::Path;

use turbine_interfaces::cdr::to_cdr;
use turbine_interfaces::{Header, RosMessage, SampleEnergy, WindSample, schema_text};

use crate::metadata::{MetadataVersion, OfferedQos};
use crate::{Bag, BagError, BagOptions, BagWriter, RecordedRun};

const QOS: OfferedQos = OfferedQos {
    depth: Some(48),
    reliable: true,
    transient_local: true,
};

fn wind(i: u64, total: u64) -> WindSample {
    WindSample {
        header: Header::at(1_400_000_000.0 + 600.0 * i as f64),
        sequence: i,
        total,
        valid: i != 2,
        measured_speed: 5.0 + i as f64,
        true_speed: 5.0 + i as f64,
        duration: 600.0,
        turbulence_intensity: 0.0,
        turbulence_seed: 0,
    }
}

fn energy(i: u64, gamma: f64) -> SampleEnergy {
    SampleEnergy {
        header: Header::at(1_400_000_600.0 + 600.0 * i as f64),
        sequence: i,
        regime: if i == 2 { 0 } else { 2 },
        valid: i != 2,
        energy: if i == 2 { 0.0 } else { 3.6e8 * gamma },
        duration: 600.0,
        gamma,
        control_steps: 0,
        fast_forwarded: 0.0,
        settled: true,
        torque_factor: gamma,
    }
}

/// A small recorded "study": 5 wind samples, two turbines.
fn write_study(dir: &Path, version: MetadataVersion) -> crate::BagMetadata {
    let mut w = BagWriter::create(
        dir,
        BagOptions {
            version,
            custom_data: [(
                crate::custom_keys::WIND_FILE.to_string(),
                "w.csv".to_string(),
            )]
            .into(),
            ..BagOptions::default()
        },
    )
    .unwrap();
    let wt = w
        .add_topic(
            "/wind",
            &WindSample::full_name(),
            &schema_text::<WindSample>(),
            &[QOS],
        )
        .unwrap();
    let topics: Vec<_> = ["/gamma_1_0", "/gamma_0_9"]
        .iter()
        .map(|ns| {
            w.add_topic(
                &format!("{ns}/sample_energy"),
                &SampleEnergy::full_name(),
                &schema_text::<SampleEnergy>(),
                &[QOS],
            )
            .unwrap()
        })
        .collect();
    for i in 0..5 {
        let t = 1_700_000_000_000_000_000 + i * 1_000_000;
        w.write(wt, t, t, &to_cdr(&wind(i, 5))).unwrap();
        for (k, g) in [1.0, 0.9].into_iter().enumerate() {
            w.write(topics[k], t + 10, t + 5, &to_cdr(&energy(i, g)))
                .unwrap();
        }
    }
    w.finish().unwrap()
}

#[test]
fn round_trip_v9_and_v5() {
    for version in [MetadataVersion::V9, MetadataVersion::V5] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let meta = write_study(&dir, version);
        assert_eq!(meta.message_count, 15);
        assert!(dir.join("run_0.mcap").exists());
        let bag = Bag::open(&dir).unwrap();
        assert_eq!(bag.metadata().version, version.number());
        assert_eq!(bag.metadata().topics.len(), 3);
        assert_eq!(bag.metadata().topics[0].offered_qos, [QOS]);
        assert_eq!(
            bag.schema("turbine_msgs/msg/WindSample").unwrap(),
            schema_text::<WindSample>()
        );
        let mut n = 0;
        bag.for_each(|m| {
            n += 1;
            assert!(m.log_time_ns >= 1_700_000_000_000_000_000);
            Ok(())
        })
        .unwrap();
        assert_eq!(n, 15);
        let run = RecordedRun::read(&bag, None).unwrap();
        assert_eq!(run.wind.len(), 5);
        // Custom data survives metadata version 5 (in the MCAP record).
        assert_eq!(run.wind_file.as_deref(), Some("w.csv"));
        assert_eq!(run.turbines.len(), 2);
        assert_eq!(run.turbines[0].name, "/gamma_1_0");
        let books = run.books().unwrap();
        assert_eq!(books[0].ledger().total_wh(), 4.0 * 1e5);
        // The bare MCAP file reads too, topics from its channels.
        let bare = Bag::open(&dir.join("run_0.mcap")).unwrap();
        assert_eq!(bare.metadata().message_count, 15);
    }
}

#[test]
fn reads_the_bag_rosbags_wrote() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sample_bag");
    let bag = Bag::open(&dir).unwrap();
    let mut topics = Vec::new();
    bag.for_each(|m| {
        topics.push(m.topic.to_string());
        Ok(())
    })
    .unwrap();
    assert_eq!(topics.len(), 10);
    assert!(
        bag.schema("std_msgs/msg/Float64")
            .unwrap()
            .contains("float64 data")
    );
    // Not a study: a clear error.
    let e = RecordedRun::read(&bag, None).unwrap_err().to_string();
    assert!(e.contains("no turbine_msgs/msg/WindSample topic"), "{e}");
}

#[test]
fn broken_bags_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("b");
    write_study(&dir, MetadataVersion::V9);
    let mcap = dir.join("b_0.mcap");
    let bytes = std::fs::read(&mcap).unwrap();

    // Truncated storage.
    for cut in [bytes.len() / 2, bytes.len() - 10, 20, 3] {
        std::fs::write(&mcap, &bytes[..cut]).unwrap();
        let e = Bag::open(&dir)
            .and_then(|b| b.for_each(|_| Ok(())))
            .unwrap_err();
        assert!(
            matches!(e, BagError::Mcap { .. } | BagError::Unfinished(_)),
            "cut {cut}: {e}"
        );
        assert!(e.to_string().contains("b_0.mcap"), "{e}");
    }
    std::fs::write(&mcap, &bytes).unwrap();

    // Counts that disagree with metadata.yaml.
    let yaml = dir.join("metadata.yaml");
    let text = std::fs::read_to_string(&yaml).unwrap();
    std::fs::write(
        &yaml,
        text.replacen("      message_count: 5", "      message_count: 6", 1),
    )
    .unwrap();
    let e = Bag::open(&dir)
        .unwrap()
        .for_each(|_| Ok(()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("lists 6 messages on /wind, the storage holds 5"),
        "{e}"
    );

    // No metadata.yaml: interrupted recording.
    std::fs::remove_file(&yaml).unwrap();
    let e = Bag::open(&dir).unwrap_err().to_string();
    assert!(e.contains("no metadata.yaml"), "{e}");

    // Not a bag at all.
    let junk = tmp.path().join("junk.mcap");
    std::fs::write(&junk, b"hello, not an mcap file at all").unwrap();
    assert!(matches!(Bag::open(&junk), Err(BagError::Mcap { .. })));
    assert!(matches!(
        Bag::open(&tmp.path().join("absent")),
        Err(BagError::Io { .. })
    ));
}

/// The inputs the `bag` fuzz target found (`fuzz/fuzz_targets/bag.rs`: 2 bytes of metadata
/// length, `metadata.yaml`, the MCAP file), kept in `tests/data/fuzz/`: each is opened and read
/// as `turbine report` does, and must end in a named error or a bag, never a panic.
#[test]
fn fuzz_findings_are_named_errors() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let input = std::fs::read(entry.unwrap().path()).unwrap();
        let len = u16::from_le_bytes([input[0], input[1]]) as usize;
        let (meta, mcap) = input[2..].split_at(len.min(input.len() - 2));
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("metadata.yaml"), meta).unwrap();
        let file = String::from_utf8_lossy(meta)
            .lines()
            .find_map(|l| {
                l.trim()
                    .strip_prefix("- ")
                    .filter(|f| f.ends_with(".mcap") && !f.contains('/') && !f.contains(".."))
                    .map(str::to_string)
            })
            .unwrap_or_else(|| "fuzz.mcap".into());
        std::fs::write(tmp.path().join(&file), mcap).unwrap();
        let outcome = Bag::open(tmp.path()).and_then(|b| {
            b.for_each(|_| Ok(()))?;
            crate::recorded::RecordedRun::read(&b, None).map(|_| ())
        });
        if let Err(e) = outcome {
            assert!(!e.to_string().is_empty());
        }
        n += 1;
    }
    assert!(n > 0, "no fuzz findings in {}", dir.display());
}

/// The `bag_reindex` fuzz target's findings (tests/data/fuzz_reindex/): MCAP files on which
/// `turbine bag reindex` must end in an error naming the file or in a bag that opens and reads,
/// never a panic. Among them: mcap 0.26.0 slices past a chunk's end when a record inside it claims
/// more bytes than the chunk holds (`sans_io/linear_reader.rs:741`; `reader::guarded` turns that
/// panic into the error), and ours: channels without topic or schema, log times past int64, a
/// serialization format with NUL bytes that broke metadata.yaml.
#[test]
fn reindex_fuzz_findings_are_named_errors() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz_reindex");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let input = std::fs::read(&path).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let bag = tmp.path().join("bag");
        std::fs::create_dir(&bag).unwrap();
        std::fs::write(bag.join("bag_0.mcap"), &input).unwrap();
        match crate::reindex(&bag, None) {
            Err(e) => assert!(
                e.to_string().contains("bag_0.mcap"),
                "{}: {e}",
                path.display()
            ),
            // Whatever it rebuilt must open and read.
            Ok(_) => {
                let b = Bag::open(&bag).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                b.for_each(|_| Ok(())).unwrap();
            }
        }
        n += 1;
    }
    assert!(n > 0, "no fuzz findings in {}", dir.display());
}

#[test]
fn writer_refuses_a_used_directory() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("x"), "x").unwrap();
    assert!(matches!(
        BagWriter::create(tmp.path(), BagOptions::default()),
        Err(BagError::Exists(_))
    ));
}

#[test]
fn incomplete_recording_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("short");
    let mut w = BagWriter::create(&dir, BagOptions::default()).unwrap();
    let wt = w
        .add_topic(
            "/wind",
            &WindSample::full_name(),
            &schema_text::<WindSample>(),
            &[QOS],
        )
        .unwrap();
    let et = w
        .add_topic(
            "/sample_energy",
            &SampleEnergy::full_name(),
            &schema_text::<SampleEnergy>(),
            &[QOS],
        )
        .unwrap();
    for i in 0..3 {
        w.write(wt, i, i, &to_cdr(&wind(i, 5))).unwrap();
        w.write(et, i, i, &to_cdr(&energy(i, 1.0))).unwrap();
    }
    w.finish().unwrap();
    let e = RecordedRun::read(&Bag::open(&dir).unwrap(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 of 5 wind samples recorded"), "{e}");
    assert!(!e.contains("interrupted"), "{e}");
}

#[test]
fn an_interrupted_recording_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("stopped");
    let mut w = BagWriter::create(&dir, BagOptions::default()).unwrap();
    let wt = w
        .add_topic(
            "/wind",
            &WindSample::full_name(),
            &schema_text::<WindSample>(),
            &[QOS],
        )
        .unwrap();
    let et = w
        .add_topic(
            "/sample_energy",
            &SampleEnergy::full_name(),
            &schema_text::<SampleEnergy>(),
            &[QOS],
        )
        .unwrap();
    for i in 0..3 {
        w.write(wt, i, i, &to_cdr(&wind(i, 5))).unwrap();
        w.write(et, i, i, &to_cdr(&energy(i, 1.0))).unwrap();
    }
    w.set_custom(crate::custom_keys::ENDED, "interrupted by SIGTERM");
    w.finish().unwrap();
    let bag = Bag::open(&dir).unwrap();
    assert_eq!(
        bag.custom_data(crate::custom_keys::ENDED),
        Some("interrupted by SIGTERM")
    );
    let e = RecordedRun::read(&bag, None).unwrap_err().to_string();
    assert!(
        e.contains("the study was interrupted (the recording ended: interrupted by SIGTERM)")
            && e.contains("3 of 5 wind samples recorded"),
        "{e}"
    );
}

/// A bag of `n` wind samples (several MCAP chunks for n ≳ 6000), finished; its messages.
fn write_long(dir: &Path, n: u64, version: MetadataVersion) -> Vec<Vec<u8>> {
    let mut w = BagWriter::create(
        dir,
        BagOptions {
            version,
            custom_data: [(crate::custom_keys::METHOD.into(), "dynamic".into())].into(),
            ..BagOptions::default()
        },
    )
    .unwrap();
    let wt = w
        .add_topic(
            "/wind",
            &WindSample::full_name(),
            &schema_text::<WindSample>(),
            &[QOS],
        )
        .unwrap();
    let et = w
        .add_topic(
            "/gamma_0_9/sample_energy",
            &SampleEnergy::full_name(),
            &schema_text::<SampleEnergy>(),
            &[QOS],
        )
        .unwrap();
    let mut written = Vec::new();
    for i in 0..n {
        let (a, b) = (to_cdr(&wind(i, n)), to_cdr(&energy(i, 0.9)));
        w.write(wt, 10 * i, 10 * i, &a).unwrap();
        w.write(et, 10 * i + 1, 10 * i, &b).unwrap();
        written.push(a);
        written.push(b);
    }
    w.finish().unwrap();
    written
}

fn messages_of(dir: &Path) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    Bag::open(dir)
        .unwrap()
        .for_each(|m| {
            out.push(m.data.to_vec());
            Ok(())
        })
        .unwrap();
    out
}

/// Cuts a finished bag as a SIGKILL of its recorder leaves it: no metadata.yaml, the MCAP file
/// ending after `len` bytes.
fn cut(dir: &Path, len: usize) {
    let mcap = dir.join(format!(
        "{}_0.mcap",
        dir.file_name().unwrap().to_string_lossy()
    ));
    let bytes = std::fs::read(&mcap).unwrap();
    std::fs::write(&mcap, &bytes[..len.min(bytes.len())]).unwrap();
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
}

#[test]
fn reindex_recovers_every_complete_record_of_a_cut_off_bag() {
    let tmp = tempfile::tempdir().unwrap();
    let master = tmp.path().join("master");
    let written = write_long(&master, 8000, MetadataVersion::V5);
    let full = std::fs::metadata(master.join("master_0.mcap"))
        .unwrap()
        .len() as usize;
    let mut recovered_counts = Vec::new();
    // Cut anywhere, from inside the header to the last byte (the file's closing magic).
    for k in 0..=25 {
        let len = 4 + k * (full - 5) / 25;
        let dir = tmp.path().join(format!("cut{k}"));
        std::fs::create_dir(&dir).unwrap();
        let stem = format!("cut{k}_0.mcap");
        std::fs::copy(master.join("master_0.mcap"), dir.join(&stem)).unwrap();
        std::fs::copy(master.join("metadata.yaml"), dir.join("metadata.yaml")).unwrap();
        cut(&dir, len);
        assert!(matches!(Bag::open(&dir), Err(BagError::NoMetadata(_))));
        match crate::reindex(&dir, None) {
            Ok(r) => {
                assert_eq!(r.rewritten.len(), 1, "cut at {len}");
                let got = messages_of(&dir);
                // What is there is what was written, in order: a prefix, nothing invented.
                assert_eq!(got[..], written[..got.len()], "cut at {len}");
                assert_eq!(r.metadata.message_count, got.len() as u64);
                let bag = Bag::open(&dir).unwrap();
                // The layout and custom data as the writer set them, and how it ended.
                assert_eq!(bag.metadata().version, 5);
                assert_eq!(bag.custom_data(crate::custom_keys::METHOD), Some("dynamic"));
                let ended = bag.custom_data(crate::custom_keys::ENDED).unwrap();
                assert!(ended.starts_with("cut off"), "{ended}");
                // The channels come with the first chunk (the writer puts them there).
                if !got.is_empty() {
                    assert_eq!(bag.metadata().topics[0].offered_qos, [QOS]);
                }
                recovered_counts.push(got.len());
                // A second reindex finds a finished file and changes nothing.
                let again = crate::reindex(&dir, None).unwrap();
                assert!(again.rewritten.is_empty());
                assert_eq!(messages_of(&dir), got);
            }
            Err(e) => {
                // Only a file cut inside its header has nothing to recover.
                assert!(len < 64, "cut at {len}: {e}");
                assert!(e.to_string().contains(&stem), "{e}");
            }
        }
        assert!(!dir.join(format!("{stem}.reindexing")).exists());
    }
    // More and more is recovered as the cut moves back, up to everything once the data
    // section is whole.
    assert!(recovered_counts.windows(2).all(|w| w[0] <= w[1]));
    assert!(recovered_counts.iter().any(|&n| n > 0 && n < written.len()));
    assert_eq!(*recovered_counts.last().unwrap(), written.len());
}

#[test]
fn reindex_of_a_finished_bag_regenerates_its_metadata_only() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let meta = write_study(&dir, MetadataVersion::V9);
    let before = std::fs::read(dir.join("run_0.mcap")).unwrap();
    std::fs::remove_file(dir.join("metadata.yaml")).unwrap();
    let r = crate::reindex(&dir, None).unwrap();
    assert!(r.rewritten.is_empty());
    assert_eq!(std::fs::read(dir.join("run_0.mcap")).unwrap(), before);
    assert_eq!(r.metadata.message_count, meta.message_count);
    assert_eq!(r.metadata.topics, meta.topics);
    assert_eq!(r.metadata.custom_data, meta.custom_data);
    // Nothing says this finished recording was cut off.
    let bag = Bag::open(&dir).unwrap();
    assert_eq!(bag.custom_data(crate::custom_keys::ENDED), None);
    assert_eq!(RecordedRun::read(&bag, None).unwrap().wind.len(), 5);
    // A directory with no MCAP file is named.
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = crate::reindex(&empty, None).unwrap_err().to_string();
    assert!(e.contains("empty") && e.contains("no .mcap file"), "{e}");
}

mod properties {
    use std::collections::BTreeMap;

    use proptest::prelude::*;
    use turbine_interfaces::cdr::{from_cdr, to_cdr};
    use turbine_interfaces::{Header, RosMessage, WindSample, schema_text};

    use crate::metadata::MetadataVersion;
    use crate::{Bag, BagOptions, BagWriter};

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Whatever is written comes back: messages byte for byte and in order, custom data
        /// (any text: quotes, newlines, unicode) through the YAML quoting.
        #[test]
        fn bags_round_trip(
            speeds in prop::collection::vec((0.0f64..40.0, any::<bool>()), 1..40),
            key in "[a-z._]{1,12}",
            value in any::<String>(),
            v5 in any::<bool>(),
        ) {
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path().join("p");
            let version = if v5 { MetadataVersion::V5 } else { MetadataVersion::V9 };
            let custom = BTreeMap::from([(key.clone(), value.clone())]);
            let mut w = BagWriter::create(&dir, BagOptions { version, custom_data: custom, ..BagOptions::default() }).unwrap();
            let t = w.add_topic("/wind", &WindSample::full_name(), &schema_text::<WindSample>(), &[]).unwrap();
            let msgs: Vec<WindSample> = speeds.iter().enumerate().map(|(i, &(v, ok))| WindSample {
                header: Header::at(600.0 * i as f64),
                sequence: i as u64,
                total: speeds.len() as u64,
                valid: ok,
                measured_speed: v,
                true_speed: v,
                duration: 600.0,
                turbulence_intensity: 0.0,
                turbulence_seed: 0,
            }).collect();
            for (i, m) in msgs.iter().enumerate() {
                w.write(t, i as u64, i as u64, &to_cdr(m)).unwrap();
            }
            w.finish().unwrap();
            let bag = Bag::open(&dir).unwrap();
            prop_assert_eq!(bag.custom_data(&key), Some(value.as_str()));
            let mut back = Vec::new();
            bag.for_each(|m| {
                back.push(from_cdr::<WindSample>(m.data, "w").unwrap());
                Ok(())
            }).unwrap();
            prop_assert_eq!(back, msgs);
        }
    }
}

#[test]
fn a_writer_that_never_finishes_leaves_a_bag_that_reindex_repairs() {
    // As a SIGKILL leaves it: no finish, no drop, whatever the buffers held is lost.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("killed");
    let mut w = BagWriter::create(&dir, BagOptions::default()).unwrap();
    let wt = w
        .add_topic(
            "/wind",
            &WindSample::full_name(),
            &schema_text::<WindSample>(),
            &[QOS],
        )
        .unwrap();
    let mut written = Vec::new();
    for i in 0..20_000 {
        let a = to_cdr(&wind(i, 20_000));
        w.write(wt, i, i, &a).unwrap();
        written.push(a);
    }
    std::mem::forget(w);
    let r = crate::reindex(&dir, None).unwrap();
    eprintln!("{:?}", r.rewritten);
    let got = messages_of(&dir);
    assert!(
        !got.is_empty() && got.len() < written.len(),
        "{}",
        got.len()
    );
    assert_eq!(got[..], written[..got.len()]);
}
