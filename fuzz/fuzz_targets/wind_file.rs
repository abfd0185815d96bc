//! Wind files (CSV with ISO-8601 or epoch time stamps): any text is a series or a named error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use turbine_core::wind::{ReadOptions, Series};

fuzz_target!(|text: &str| {
    if let Ok(s) = Series::parse(text, "fuzz.csv", &ReadOptions::wind()) {
        // What the study does with a series next.
        let _ = s.valid();
        let _ = s.len();
    }
});
