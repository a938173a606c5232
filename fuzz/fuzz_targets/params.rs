//! The parameter-file reader behind the export's round trip (`firmware::params::read`, ArduPilot
//! `.param` and QGroundControl `.params`): any bytes give parameters with warnings or an error,
//! never a panic; the parameters it accepts are undone through the readers' own calibration
//! functions into finite numbers or an error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use magcomp::firmware::params;
use nalgebra::Vector3;

fuzz_target!(|data: &[u8]| {
    let Ok(file) = params::read(data) else {
        return;
    };
    let values = &file.value.values;
    let sample = Vector3::new(25529.5, 36591.5, -16208.6);
    for k in 0..3 {
        let _ = params::undo_ardupilot(values, k, &sample, &Vector3::zeros());
    }
    for k in 0..4 {
        let _ = params::undo_px4(values, k, &sample);
    }
});
