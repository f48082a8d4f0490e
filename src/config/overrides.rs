//! Overrides of rig values by dotted key (`inner_damping.log_decrement = 0.1`,
//! `bearing[1].gap = 4e-4`), from scenarios and `sweep --set`: applied to the rig's TOML
//! document before it is validated, so an override is checked like the file itself.

use toml::{Table, Value};

/// Sets `key` (dotted, with `[i]` array indices) to `value` in `doc`; missing tables are
/// created, array elements must exist. Returns a message on a bad path.
pub fn set(doc: &mut Table, key: &str, value: Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut table = doc;
    for (i, part) in parts.iter().enumerate() {
        let (name, index) = match part.find('[') {
            Some(open) if part.ends_with(']') => {
                let idx: usize = part[open + 1..part.len() - 1]
                    .parse()
                    .map_err(|_| format!("`{part}`: bad index"))?;
                (&part[..open], Some(idx))
            }
            _ => (*part, None),
        };
        if name.is_empty() {
            return Err(format!("empty key part in `{key}`"));
        }
        let last = i + 1 == parts.len();
        match index {
            None if last => {
                table.insert(name.to_string(), value);
                return Ok(());
            }
            None => {
                let entry = table
                    .entry(name.to_string())
                    .or_insert_with(|| Value::Table(Table::new()));
                table = entry
                    .as_table_mut()
                    .ok_or_else(|| format!("`{name}` in `{key}` is not a table"))?;
            }
            Some(idx) => {
                let array = table
                    .get_mut(name)
                    .and_then(Value::as_array_mut)
                    .ok_or_else(|| format!("`{name}` in `{key}` is not an array of tables"))?;
                let len = array.len();
                let element = array
                    .get_mut(idx)
                    .ok_or_else(|| format!("`{name}[{idx}]`: the rig has {len}"))?;
                if last {
                    *element = value;
                    return Ok(());
                }
                table = element
                    .as_table_mut()
                    .ok_or_else(|| format!("`{name}[{idx}]` is not a table"))?;
            }
        }
    }
    Err(format!("empty key `{key}`"))
}

/// Parses the text of one override value as TOML (`0.1`, `"relay"`, `[0.05, 0.1]`, `true`).
pub fn parse_value(text: &str) -> Result<Value, String> {
    let doc: Table = toml::from_str(&format!("v = {text}"))
        .map_err(|e| format!("`{text}` is not a TOML value: {}", e.message()))?;
    doc.get("v").cloned().ok_or_else(|| "no value".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_nested_and_indexed_keys() {
        let mut doc: Table = toml::from_str("[a]\nb = 1\n[[c]]\nd = 2\n[[c]]\nd = 3\n").unwrap();
        set(&mut doc, "a.b", Value::Integer(5)).unwrap();
        set(&mut doc, "c[1].d", Value::Float(0.5)).unwrap();
        set(&mut doc, "e.f", Value::Boolean(true)).unwrap();
        assert_eq!(doc["a"]["b"].as_integer(), Some(5));
        assert_eq!(doc["c"].as_array().unwrap()[1]["d"].as_float(), Some(0.5));
        assert_eq!(doc["e"]["f"].as_bool(), Some(true));
        assert!(set(&mut doc, "c[7].d", Value::Integer(1)).is_err());
        assert!(set(&mut doc, "a.b.c", Value::Integer(1)).is_err());
    }

    #[test]
    fn parses_values() {
        assert_eq!(parse_value("0.1").unwrap().as_float(), Some(0.1));
        assert_eq!(parse_value("\"relay\"").unwrap().as_str(), Some("relay"));
        assert!(parse_value("[0.05, 0.1]").unwrap().is_array());
        assert!(parse_value("= 3").is_err());
    }
}
