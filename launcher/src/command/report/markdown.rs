//! `report.md`: the flight's header, any damage to its log, the summary as a table, and the
//! charts.

use oats_shared::flight_log::{Damage, Ending};
use std::fmt::Write as _;

/// What the report says of the log it was made from.
pub struct LogFacts<'a> {
    /// The mission's name, from the log's header.
    pub mission: &'a str,
    pub seed: u64,
    /// The tick, seconds.
    pub dt_s: f64,
    /// Whole records read.
    pub records: usize,
    /// Where the log is damaged (the reader skipped to the next good record).
    pub damage: &'a [Damage],
    /// How the log's file ends (cut off: inside a record or a marker, or without its end mark).
    pub ending: Ending,
}

/// The report's text: the log's facts, the summary (when the run folder has one) and a link
/// to each chart file.
pub fn markdown(
    log: &LogFacts<'_>,
    summary: Option<&serde_json::Value>,
    charts: &[&str],
) -> String {
    let mut md = format!("# Flight report: {}\n\n", log.mission);
    for d in log.damage {
        let _ = writeln!(
            md,
            "**The flight log is damaged**: {d}. The records around the damage are shown.\n"
        );
    }
    if log.ending == Ending::TornEndMark {
        let _ = writeln!(
            md,
            "**The flight log was not closed whole**: it {}; every record is shown.\n",
            log.ending.says()
        );
    } else if log.ending.cut_off() {
        let _ = writeln!(
            md,
            "**The flight log is truncated**: it {}; everything up to the last whole record is shown.\n",
            log.ending.says()
        );
    }
    let _ = writeln!(
        md,
        "Seed {}, tick {} s, {} records.\n",
        log.seed, log.dt_s, log.records
    );
    if let Some(serde_json::Value::Object(m)) = summary {
        md.push_str("| field | value |\n|---|---|\n");
        // Scalars and lists first, then each table of the summary (latency, CPU, restarts…)
        // flattened as `table.field`; numbers to a readable precision.
        for (k, v) in m.iter().filter(|(_, v)| !v.is_object()) {
            let _ = writeln!(md, "| {k} | {} |", readable(v));
        }
        for (k, v) in m.iter().filter(|(_, v)| v.is_object()) {
            for (field, value) in v.as_object().into_iter().flatten() {
                let _ = writeln!(md, "| {k}.{field} | {} |", readable(value));
            }
        }
        md.push('\n');
    }
    for name in charts {
        let _ = writeln!(md, "![{name}]({name})\n");
    }
    md
}

/// A summary value for the report's table: numbers to four significant digits, strings bare,
/// lists and tables as compact JSON of such numbers.
fn readable(v: &serde_json::Value) -> String {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x != 0.0 && (x.abs() >= 1e5 || x.abs() < 1e-3) {
                format!("{x:.3e}")
            } else {
                let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
                format!("{x:.digits$}")
            }
        }
        Value::String(s) => s.clone(),
        Value::Array(items) => format!(
            "[{}]",
            items.iter().map(readable).collect::<Vec<_>>().join(", ")
        ),
        Value::Object(m) => format!(
            "{{{}}}",
            m.iter()
                .map(|(k, v)| format!("{k}: {}", readable(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::readable;
    use serde_json::json;

    #[test]
    fn summary_values_read_at_four_significant_digits() {
        assert_eq!(readable(&json!(0.5153185236569001)), "0.5153");
        assert_eq!(readable(&json!(4711.827108142616)), "4712");
        assert_eq!(readable(&json!(2.5888327157430018)), "2.589");
        assert_eq!(readable(&json!(1.5e-5)), "1.500e-5");
        assert_eq!(readable(&json!(12)), "12");
        assert_eq!(readable(&json!("completed")), "completed");
        assert_eq!(readable(&json!([1.23456, 7])), "[1.235, 7]");
        assert_eq!(readable(&json!({"p50_us": 97.0912})), "{p50_us: 97.09}");
    }
}
