//! ROS 2 parameters files (`/**: ros__parameters: …`), applied to the turbine's parameters.
#![no_main]

use libfuzzer_sys::fuzz_target;
use turbine_core::params::file::ParamsFile;

fuzz_target!(|text: &str| {
    if let Ok(file) = ParamsFile::parse(text, "fuzz.params.yaml") {
        let mut params = turbine_core::TurbineParams::default();
        let _ = file.apply_all(&mut [&mut params], "/turbine/generator_plant", &[]);
    }
});
