//! Key patching: set a number at a dotted key path (`robot.motor.gear_ratio`,
//! `controller.kp[0]`) in a scenario's TOML tree.

fn parse_segment(seg: &str) -> Option<(&str, Option<usize>)> {
    match seg.split_once('[') {
        None => Some((seg, None)),
        Some((name, rest)) => {
            let idx = rest.strip_suffix(']')?.parse().ok()?;
            Some((name, Some(idx)))
        }
    }
}

/// Sets the number at `key` (dotted path, `name[i]` for an array element) in `root`,
/// creating missing tables and leaves (the scenario's validation then rejects keys that do
/// not exist). An existing non-numeric value is an error.
pub fn set_key(root: &mut toml::Value, key: &str, x: f64) -> Result<(), String> {
    let segs: Vec<&str> = key.split('.').collect();
    let mut cur = root;
    for (j, seg) in segs.iter().enumerate() {
        let last = j + 1 == segs.len();
        let (name, index) = parse_segment(seg)
            .filter(|(n, _)| !n.is_empty())
            .ok_or_else(|| format!("\"{seg}\" is not a key name or name[index]"))?;
        let table = cur
            .as_table_mut()
            .ok_or_else(|| format!("\"{}\" is not a table", segs[..j].join(".")))?;
        let numeric =
            |v: &toml::Value| matches!(v, toml::Value::Float(_) | toml::Value::Integer(_));
        match index {
            None if last => {
                if let Some(v) = table.get(name).filter(|v| !numeric(v)) {
                    return Err(format!("found {v} (not a number), expected a numeric key"));
                }
                table.insert(name.to_string(), toml::Value::Float(x));
                return Ok(());
            }
            None => {
                cur = table
                    .entry(name.to_string())
                    .or_insert_with(|| toml::Value::Table(Default::default()));
            }
            Some(i) => {
                let arr = table
                    .get_mut(name)
                    .and_then(|v| v.as_array_mut())
                    .ok_or_else(|| {
                        format!(
                            "\"{name}\" is not an array in the base scenario (set it there first)"
                        )
                    })?;
                let len = arr.len();
                let el = arr
                    .get_mut(i)
                    .ok_or_else(|| format!("index {i} is outside \"{name}\" (length {len})"))?;
                if last {
                    if !numeric(el) {
                        return Err(format!("found {el} (not a number), expected a number"));
                    }
                    *el = toml::Value::Float(x);
                    return Ok(());
                }
                cur = el;
            }
        }
    }
    Err("an empty key".into())
}
