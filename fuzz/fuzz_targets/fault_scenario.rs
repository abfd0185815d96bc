//! Fault scenario files, parsed and checked against the paper's turbine.
#![no_main]

use libfuzzer_sys::fuzz_target;
use turbine_core::Turbine;
use turbine_core::faults::FaultScenario;

fuzz_target!(|text: &str| {
    if let Ok(s) = FaultScenario::parse(text, "fuzz.yaml") {
        let _ = s.validate_model(&Turbine::paper(), &[1.0, 0.9, 0.8, 0.7]);
    }
});
