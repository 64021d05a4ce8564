//! The scenario parser and validator on arbitrary bytes: any input is either rejected with an
//! error naming the file and key, or accepted and then flies a few iterations without a panic
//! and without a non-finite position.
#![no_main]

use echelon::{Mission, Scenario};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let scenario = match Scenario::from_toml_str(text, "fuzz.toml") {
        Ok(s) => s,
        Err(e) => {
            assert_eq!(e.file, "fuzz.toml");
            assert!(!e.key.is_empty() && !e.reason.is_empty(), "{e}");
            return;
        }
    };
    // Big swarms are valid but slow to fly here: the validator is what is being fuzzed.
    if scenario.count > 64 {
        return;
    }
    let Ok(mut mission) = Mission::new(scenario) else {
        return;
    };
    for _ in 0..30 {
        if !mission.step() {
            break;
        }
    }
    let run = mission.finish();
    for frame in &run.frames {
        assert!(frame.positions.iter().all(|p| p.is_finite()));
        assert!(frame.formation_error.is_finite());
    }
});
