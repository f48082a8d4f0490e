//! JSON for people and scripts alike: numbers rounded to the digits the inputs carry.

/// Significant digits of the numbers in JSON written for people and scripts alike: more than
/// any input of a rig file carries, few enough that `5.4` does not print as
/// `5.3999999999999995`.
pub const JSON_DIGITS: usize = 6;

/// `v` with every non-integer number rounded to `digits` significant digits (integers, and
/// numbers already exact to that many digits, unchanged).
pub fn round_json(v: serde_json::Value, digits: usize) -> serde_json::Value {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            // `{:.Ne}` rounds to N+1 significant digits; parsing back gives the shortest
            // float that prints as that.
            let r: f64 = format!("{:.*e}", digits.saturating_sub(1), x)
                .parse()
                .unwrap_or(x);
            serde_json::Number::from_f64(r).map_or(Value::Null, Value::Number)
        }
        Value::Array(a) => Value::Array(a.into_iter().map(|x| round_json(x, digits)).collect()),
        Value::Object(o) => Value::Object(
            o.into_iter()
                .map(|(k, x)| (k, round_json(x, digits)))
                .collect(),
        ),
        other => other,
    }
}
