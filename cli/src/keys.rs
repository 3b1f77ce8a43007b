//! Help texts that list every key a config file accepts, with its default, from the config's own
//! defaults, so `--help` and the code cannot disagree. Keys without a default (an unset
//! `Option`) are listed too, commented out.

use serde_json::Value;

/// `intro`, then every key of `defaults` as TOML with its default value; a key whose default is
/// unset is shown as a comment.
pub fn keys_help(intro: &str, defaults: &impl serde::Serialize) -> String {
    let value = serde_json::to_value(defaults).expect("a config's defaults serialise");
    let mut keys = String::new();
    write_table(&mut keys, "", &value);
    format!(
        "{intro}\n\nEvery key, with its default (unknown keys are refused):\n\n{}",
        keys.trim_start()
    )
}

/// Writes the plain keys of `table` as `key = value` lines, then each sub-table under its
/// `[path]` header.
fn write_table(out: &mut String, path: &str, table: &Value) {
    let Value::Object(entries) = table else {
        return;
    };
    for (key, value) in entries.iter().filter(|(_, v)| !v.is_object()) {
        match toml::Value::try_from(value) {
            Ok(v) if !value.is_null() => out.push_str(&format!("{key} = {v}\n")),
            _ => out.push_str(&format!("# {key} = (unset by default)\n")),
        }
    }
    for (key, value) in entries.iter().filter(|(_, v)| v.is_object()) {
        let inner = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        out.push_str(&format!("\n[{inner}]\n"));
        write_table(out, &inner, value);
    }
}

#[cfg(test)]
mod tests {
    use super::keys_help;

    #[test]
    fn every_key_is_listed_with_its_default_unset_ones_commented() {
        #[derive(serde::Serialize)]
        struct Path {
            ahead_m: Option<f64>,
            window: f64,
        }
        #[derive(serde::Serialize)]
        struct Config {
            steps: usize,
            lr: f64,
            name: String,
            path: Path,
        }
        let help = keys_help(
            "A config.",
            &Config {
                steps: 3,
                lr: 0.5,
                name: "x".into(),
                path: Path {
                    ahead_m: None,
                    window: 1.5,
                },
            },
        );
        assert!(help.starts_with("A config.\n\n"), "{help}");
        for line in [
            "steps = 3\n",
            "lr = 0.5\n",
            "name = \"x\"\n",
            "\n[path]\n",
            "# ahead_m = (unset by default)\n",
            "window = 1.5\n",
        ] {
            assert!(help.contains(line), "{line:?} missing from {help}");
        }
        // Plain keys come before the tables, as TOML needs.
        assert!(help.find("steps = 3").unwrap() < help.find("[path]").unwrap());
    }
}
