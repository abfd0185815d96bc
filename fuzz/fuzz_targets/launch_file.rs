//! ROS 2 YAML launch files with their substitutions (`$(var)`, `$(env)`, `$(dirname)`, …).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let Ok(dir) = tempfile::tempdir() else { return };
    let path = dir.path().join("fuzz.launch.yaml");
    if std::fs::write(&path, text).is_err() {
        return;
    }
    let args = vec![("gamma".to_string(), "0.9".to_string())];
    let _ = turbine_ros::launch::load(&path, &args, &|_| None);
});
