//! The report JSON that `magcomp apply` (and the page's apply step) reads back:
//! `report::model_from_json` must turn any text into a model or an error, never a panic, and a
//! model it accepts must compensate a sample into finite numbers or say why not.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nalgebra::Vector3;

fuzz_target!(|data: &[u8]| {
    // The CLI reads the file as UTF-8 text and refuses anything else before parsing.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(model) = magcomp::report::model_from_json(text) {
        // One value per regressor the model names, as a bound log would supply them.
        let regressors = vec![1.0; model.regressors.len()];
        let _ = model.body(&Vector3::new(25529.5, 36591.5, -16208.6), &regressors);
        let _ = model.rotate_reference(&Vector3::new(20000.0, 1000.0, 40000.0));
    }
});
