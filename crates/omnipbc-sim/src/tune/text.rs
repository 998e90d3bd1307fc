//! The tuned scenario: the scenario's own text with the tuned gains written into
//! `[controller]` (through `toml_edit`, so that comments, order and layout survive).

use crate::scenario::tune_table::TunedGain;

/// `text` with each of `gains` set to its value in `values` (in `[controller]`); only the
/// numbers change. The text must be a scenario whose `[controller]` holds the keys.
pub fn tuned_text(text: &str, gains: &[TunedGain], values: &[f64]) -> Result<String, String> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| format!("{e}"))?;
    let controller = doc
        .get_mut("controller")
        .and_then(|c| c.as_table_like_mut())
        .ok_or("no [controller] table")?;
    for (g, x) in gains.iter().zip(values) {
        let item = controller
            .get_mut(&g.key)
            .ok_or_else(|| format!("controller.{} is missing", g.key))?;
        match &g.axes {
            Some(axes) => {
                let arr = item
                    .as_array_mut()
                    .ok_or_else(|| format!("controller.{} is not an array", g.key))?;
                for &i in axes {
                    let el = arr
                        .get_mut(i)
                        .ok_or_else(|| format!("controller.{}[{i}] is missing", g.key))?;
                    let decor = el.decor().clone();
                    *el = toml_edit::Value::from(*x);
                    *el.decor_mut() = decor;
                }
            }
            None => {
                let v = item
                    .as_value_mut()
                    .ok_or_else(|| format!("controller.{} is not a number", g.key))?;
                let decor = v.decor().clone();
                *v = toml_edit::Value::from(*x);
                *v.decor_mut() = decor;
            }
        }
    }
    Ok(doc.to_string())
}
