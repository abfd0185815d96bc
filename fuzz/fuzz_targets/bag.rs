//! Bags (`metadata.yaml` + one MCAP file), opened and analysed as `turbine report` does. The
//! input is the metadata's length (2 bytes, little-endian), the metadata, then the MCAP file,
//! which is stored under the name the metadata gives (or `fuzz.mcap`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use turbine_bag::reader::Bag;
use turbine_bag::recorded::RecordedRun;

fuzz_target!(|data: &[u8]| {
    if data.len() < 2 {
        return;
    }
    let n = u16::from_le_bytes([data[0], data[1]]) as usize;
    let rest = &data[2..];
    let (meta, mcap) = rest.split_at(n.min(rest.len()));
    let Ok(dir) = tempfile::tempdir() else { return };
    let text = String::from_utf8_lossy(meta);
    let file = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("- ").filter(|f| f.ends_with(".mcap")))
        .filter(|f| !f.contains('/') && !f.contains(".."))
        .unwrap_or("fuzz.mcap");
    if std::fs::write(dir.path().join("metadata.yaml"), meta).is_err()
        || std::fs::write(dir.path().join(file), mcap).is_err()
    {
        return;
    }
    if let Ok(bag) = Bag::open(dir.path()) {
        let _ = bag.for_each(|_| Ok(()));
        let _ = RecordedRun::read(&bag, None);
    }
});
