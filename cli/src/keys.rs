//! Help texts that list every key a config file accepts, with its default, from the config's own
//! defaults, so `--help` and the code cannot disagree.

/// `intro`, then every key of `defaults` as TOML with its default value.
pub fn keys_help(intro: &str, defaults: &impl serde::Serialize) -> String {
    let keys = toml::to_string(defaults).expect("a config's defaults serialise to TOML");
    format!("{intro}\n\nEvery key, with its default (unknown keys are refused):\n\n{keys}")
}

#[cfg(test)]
mod tests {
    use super::keys_help;

    #[test]
    fn every_key_is_listed_with_its_default() {
        #[derive(serde::Serialize)]
        struct Config {
            steps: usize,
            lr: f64,
        }
        let help = keys_help("A config.", &Config { steps: 3, lr: 0.5 });
        assert!(help.starts_with("A config.\n\n"), "{help}");
        assert!(
            help.contains("steps = 3\n") && help.contains("lr = 0.5\n"),
            "{help}"
        );
    }
}
