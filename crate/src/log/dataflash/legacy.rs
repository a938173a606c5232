//! What old DataFlash logs leave unsaid: the clock of each message, the units of logs without
//! `FMTU`, and the historical layouts of the `GPS` message.
//!
//! Clock. A message's boot time is its first field when that is labelled `TimeUS`
//! (microseconds; ArduPilot ≥ 3.3, 2015) or `TimeMS` (milliseconds; ArduPilot 3.0–3.3-dev).
//! The label decides, not the type character. The old `GPS`/`GPS2` layouts start with `Status`
//! and carry their boot time in the last field `T` (milliseconds, `hal.scheduler->millis()`),
//! because their `TimeMS` is the GPS time of week. Any other message without a clock takes the
//! boot time of the last timed message before it in the file (the logger writes in order); the
//! reader counts these.
//!
//! Units without `FMTU`. `FMTU`/`MULT` appeared with ArduPilot 3.6 (2018). Before that the units
//! are fixed by the firmware's C structs (`DataFlash.h`/`LogStructure.h`, `Log.pde`/`Log.cpp` of
//! each vehicle), and the format characters say the rest: `c`, `C`, `e`, `E` are hundredths (the
//! `ardupilot-binlog` crate already divides them by 100) and `L` is degrees × 1e7. The integer
//! fields that are scaled without saying so, by layout:
//!
//! | message.field | type | stored as | source |
//! | --- | --- | --- | --- |
//! | `CURR.Volt`, `CURR.Volt2` | `h` | volts × 100 | ArduCopter 3.2 `Log_Write_Current`: `(int16_t)(battery.voltage() * 100.0f)` |
//! | `CURR.Curr` | `h` | amperes × 100 | same: `(int16_t)(battery.current_amps() * 100.0f)` |
//! | `CURR.Vcc` | `h`, `H` | millivolts | same: `board_voltage() * 1000` |
//! | `CURR.ThrOut`, `CURR.Throttle` | `h` | 0…1000 | same: `g.rc_3.servo_out` |
//! | `CTUN.ThrOut`, `CTUN.ThrIn` (Copter) | `h` | 0…1000 | ArduCopter 3.2 `Log_Write_Control_Tuning`: `g.rc_3.servo_out`, `control_in` |
//! | `MAG.MagX..`, `OfsX..`, `MOfsX..` | `h` | milligauss | `log_Compass` (`mag_x = mag_field.x`, mG); later `FMTU` says `G` × `C` |
//! | `GPS.Lat`, `GPS.Lng`, any `L` | `L` | degrees × 1e7 | `LogStructure.h`: `L : int32_t latitude/longitude` |
//! | `GPS.Alt`, `GPS.RelAlt` | `e` | metres × 100 | `log_GPS`: `altitude_cm` |
//!
//! Layouts with `f` (float) fields (`CURR` of 3.4–3.5 `QfffffH…`, `BAT`, `CTUN.ThO`) are already
//! in volts, amperes and 0–1 and need nothing. With `FMTU` present the log's own multipliers are
//! applied instead (see the parent module) and this table is not used.
//!
//! GPS layouts, oldest first (ArduPilot `DataFlash.h`, then `AP_GPS/LogStructure.h`):
//!
//! | era | format | labels |
//! | --- | --- | --- |
//! | 3.0–3.3-dev (2013–2015) | `BIHBcLLeeEefI` | `Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T` |
//! | `GPS2`, same era | `BIHBcLLeEefIBI` | `Status,TimeMS,Week,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,T,DSc,DAg` |
//! | 3.3–3.4 | `QBIHBcLLeeEefB` | `TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,U` |
//! | 3.5–4.0 | `QBIHBcLLefffB` (+`f` `Yaw` later) | `TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,[Yaw,]U` |
//! | ≥ 4.1 | `QBBIHBcLLeffffB` | `TimeUS,I,Status,GMS,GWk,…` (instance `I`) |
//!
//! The reader finds the fields by name: GPS milliseconds of week `GMS`, or `TimeMS` when a `Week`
//! field is present; the week `GWk` or `Week`; status `Status` (3 = 3D fix or better); `Lat`,
//! `Lng`, `Alt` (above mean sea level). A layout without a week field gives a position but no
//! UTC (a time of week alone does not fix the date).

/// The unit scale of a field of a log without `FMTU`: the factor from the decoded value (after
/// the crate's division of `c/C/e/E` by 100) to the unit named beside it. `labels` are all the
/// message's labels: Copter's `CTUN` (with `ThrIn`) is told from Plane's (whose `ThrOut` is a
/// percentage and is left as it is) by them.
pub fn scale_without_fmtu(
    message: &str,
    labels: &[String],
    label: &str,
    format: char,
) -> Option<(f64, &'static str)> {
    let base = message.trim_end_matches(|c: char| c.is_ascii_digit());
    let copter_ctun = labels.iter().any(|l| l == "ThrIn");
    Some(match (base, label, format) {
        ("CURR", "Volt" | "Volt2", 'h') => (0.01, "V"),
        ("CURR", "Curr", 'h') => (0.01, "A"),
        ("CURR", "Vcc", 'h' | 'H') => (0.001, "V"),
        ("CURR", "ThrOut" | "Throttle", 'h') => (0.001, "0–1"),
        ("CTUN", "ThrOut" | "ThrIn", 'h') if copter_ctun => (0.001, "0–1"),
        (_, _, 'L') => (1e-7, "deg"),
        _ => return None,
    })
}

/// The field that holds a message's boot time, and its factor to seconds, when the message has
/// a clock: `TimeUS` (µs) or `TimeMS` (ms) first, or, in the old GPS layouts, boot milliseconds
/// in `T` beside a `Week` (where `TimeMS` is the GPS time of week).
pub fn time_field(labels: &[String]) -> Option<(usize, f64)> {
    match labels.first()?.as_str() {
        "TimeUS" => Some((0, 1e-6)),
        "TimeMS" => Some((0, 1e-3)),
        _ => {
            let k = labels.iter().position(|l| l == "T")?;
            labels.iter().any(|l| l == "Week").then_some((k, 1e-3))
        }
    }
}

/// The labels of the GPS time of week (milliseconds) and week number, in any layout.
pub fn gps_time_labels(labels: &[String]) -> Option<(&'static str, &'static str)> {
    let has = |l: &str| labels.iter().any(|x| x == l);
    if has("GMS") && has("GWk") {
        Some(("GMS", "GWk"))
    } else if has("TimeMS") && has("Week") {
        Some(("TimeMS", "Week"))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn clocks_by_layout() {
        assert_eq!(time_field(&s(&["TimeUS", "X"])), Some((0, 1e-6)));
        assert_eq!(time_field(&s(&["TimeMS", "X"])), Some((0, 1e-3)));
        let old_gps = s(&["Status", "TimeMS", "Week", "Lat", "T"]);
        assert_eq!(time_field(&old_gps), Some((4, 1e-3)));
        assert_eq!(time_field(&s(&["NLon", "T"])), None);
        assert_eq!(gps_time_labels(&old_gps), Some(("TimeMS", "Week")));
        assert_eq!(
            gps_time_labels(&s(&["TimeUS", "GMS", "GWk"])),
            Some(("GMS", "GWk"))
        );
    }

    #[test]
    fn old_current_is_centiamperes() {
        let none: Vec<String> = Vec::new();
        assert_eq!(
            scale_without_fmtu("CURR", &none, "Curr", 'h'),
            Some((0.01, "A"))
        );
        assert_eq!(scale_without_fmtu("CURR", &none, "Curr", 'f'), None);
        let copter = s(&["TimeMS", "ThrIn", "AngBst", "ThrOut"]);
        let plane = s(&["TimeUS", "NavRoll", "Roll", "ThrOut"]);
        assert_eq!(
            scale_without_fmtu("CTUN", &copter, "ThrOut", 'h'),
            Some((0.001, "0–1"))
        );
        assert_eq!(scale_without_fmtu("CTUN", &plane, "ThrOut", 'h'), None);
        assert_eq!(
            scale_without_fmtu("GPS", &none, "Lat", 'L'),
            Some((1e-7, "deg"))
        );
    }
}
