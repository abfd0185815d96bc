//! Command lines (`--ros-args -r … -p … --params-file …`): NUL-separated arguments.
#![no_main]

use libfuzzer_sys::fuzz_target;
use turbine_ros::args::RosArgs;

fuzz_target!(|text: &str| {
    let argv: Vec<&str> = text.split('\0').collect();
    let _ = RosArgs::parse(argv);
});
