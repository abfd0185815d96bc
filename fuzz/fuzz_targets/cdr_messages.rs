//! CDR decoding (the decoder RustDDS uses, cdr-encoding) of every type a node subscribes to:
//! the first byte picks the type, the rest is the sample as it comes from the network.
#![no_main]

use libfuzzer_sys::fuzz_target;
use turbine_interfaces::cdr::from_cdr;
use turbine_interfaces::*;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, bytes)) = data.split_first() else {
        return;
    };
    match pick % 11 {
        0 => drop(from_cdr::<WindSample>(bytes, "WindSample")),
        1 => drop(from_cdr::<GeneratorState>(bytes, "GeneratorState")),
        2 => drop(from_cdr::<TorqueCommand>(bytes, "TorqueCommand")),
        3 => drop(from_cdr::<SampleEnergy>(bytes, "SampleEnergy")),
        4 => drop(from_cdr::<EnergyReport>(bytes, "EnergyReport")),
        5 => drop(from_cdr::<StudyProgress>(bytes, "StudyProgress")),
        6 => drop(from_cdr::<RecorderProgress>(bytes, "RecorderProgress")),
        7 => drop(from_cdr::<GammaEstimate>(bytes, "GammaEstimate")),
        8 => drop(from_cdr::<MonitorSample>(bytes, "MonitorSample")),
        9 => drop(from_cdr::<DiagnosticArray>(bytes, "DiagnosticArray")),
        _ => drop(from_cdr::<Clock>(bytes, "Clock")),
    }
});
