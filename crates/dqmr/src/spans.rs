//! Where each key of a TOML file is, so that an error about a field can point at its line.
//!
//! ```
//! let text = "duration = 60.0\n[gains]\nkp = \"4\"\n";
//! let at = dqmr::spans::key_positions(text).unwrap();
//! assert!(at.contains(&("gains.kp".to_string(), 3, 1)));
//! ```

use crate::error::{Error, Result};
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// `(field path, line, column)` of every key and array element in `text`, 1-based; paths are
/// written as dqmr's errors write them: `gains.kp`, `disturbances[1].duration`.
pub fn key_positions(text: &str) -> Result<Vec<(String, usize, usize)>> {
    let table = DeTable::parse(text).map_err(|e| Error::Parse(e.to_string()))?;
    let starts: Vec<usize> = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
    let at = |offset: usize| {
        let line = starts.partition_point(|&s| s <= offset);
        (line, text[starts[line - 1]..offset].chars().count() + 1)
    };
    let mut out = Vec::new();
    walk_table(table.get_ref(), "", &at, &mut out);
    Ok(out)
}

fn walk_table(table: &DeTable, prefix: &str, at: &dyn Fn(usize) -> (usize, usize), out: &mut Vec<(String, usize, usize)>) {
    for (key, value) in table {
        let path = if prefix.is_empty() { key.get_ref().to_string() } else { format!("{prefix}.{}", key.get_ref()) };
        let (line, col) = at(key.span().start);
        out.push((path.clone(), line, col));
        walk_value(value, &path, at, out);
    }
}

fn walk_value(value: &Spanned<DeValue>, path: &str, at: &dyn Fn(usize) -> (usize, usize), out: &mut Vec<(String, usize, usize)>) {
    match value.get_ref() {
        DeValue::Table(t) => walk_table(t, path, at, out),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let p = format!("{path}[{i}]");
                let (line, col) = at(item.span().start);
                out.push((p.clone(), line, col));
                walk_value(item, &p, at, out);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_of_tables_dotted_keys_and_arrays_of_tables_are_found_on_their_lines() {
        let text = "name = \"x\"\n\n[vehicle]\ncant_deg = 20.0\nrotor.k_f = 1\n\n[[disturbances]]\nkind = \"hold\"\n\n[[disturbances]]\n  kind = \"pulse\"\nforce = [1, 2, 3]\n";
        let at = key_positions(text).unwrap();
        let find = |p: &str| at.iter().find(|(q, _, _)| q == p).map(|(_, l, c)| (*l, *c));
        assert_eq!(find("name"), Some((1, 1)));
        assert_eq!(find("vehicle.cant_deg"), Some((4, 1)));
        assert_eq!(find("vehicle.rotor.k_f"), Some((5, 7)));
        assert_eq!(find("disturbances[0].kind"), Some((8, 1)));
        assert_eq!(find("disturbances[1].kind"), Some((11, 3)));
        assert_eq!(find("disturbances[1].force[2]"), Some((12, 16)));
        assert!(key_positions("a = [").is_err());
    }
}
