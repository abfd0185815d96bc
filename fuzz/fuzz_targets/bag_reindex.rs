//! `turbine bag reindex` on a bag directory holding one (cut-off, or hostile) MCAP file, then the
//! rebuilt bag opened and read as `turbine report` does.
#![no_main]

use libfuzzer_sys::fuzz_target;
use turbine_bag::reader::Bag;

fuzz_target!(|data: &[u8]| {
    let Ok(dir) = tempfile::tempdir() else { return };
    let bag = dir.path().join("bag");
    if std::fs::create_dir(&bag).is_err() || std::fs::write(bag.join("bag_0.mcap"), data).is_err()
    {
        return;
    }
    if turbine_bag::reindex(&bag, None).is_ok() {
        // What reindex wrote must be a bag our reader takes.
        let b = Bag::open(&bag).expect("a reindexed bag opens");
        b.for_each(|_| Ok(())).expect("a reindexed bag reads");
    }
});
