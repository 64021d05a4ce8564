//! Keys a valid file sets that do nothing for its swarm as the file stands: said, not refused.
//! A variant (`echelon ablate`'s `params.resilient = true`), the command line or a fault can
//! make such a key count, so a file that holds one is not wrong, but a user who set it should
//! hear that it is idle (a `resilient_f` set without `resilient`, read by nothing).

use super::{Scenario, ScenarioError};
use crate::formation::{EXACT_MAX, ShapeKind, uses_subswarms};
use crate::params::Coordination;

impl Scenario {
    /// Each key the file sets that does nothing for this scenario, with why (the same shape as
    /// a [`ScenarioError`]: file, key, reason). Read from the file's text (`source`), since a
    /// default and a value set to it are one once validated.
    pub fn idle_keys(&self) -> Vec<ScenarioError> {
        let Ok(table) = self.source.parse::<toml::Table>() else {
            return Vec::new();
        };
        let set = |table_name: &str, key: &str| {
            (table.get(table_name).and_then(|t| t.as_table())).is_some_and(|t| t.contains_key(key))
        };
        let p = &self.params;
        let mut idle = Vec::new();
        let mut say = |key: &str, reason: String| {
            idle.push(ScenarioError {
                file: self.origin.clone(),
                key: key.to_string(),
                reason,
            });
        };
        if set("formation", "four") && self.count < 4 {
            say(
                "formation.four",
                format!(
                    "shapes a formation of four, and the swarm has {} UAVs (it never grows)",
                    self.count
                ),
            );
        }
        let flat = !uses_subswarms(&self.shape, self.subswarms, self.count);
        for key in ["subswarm", "subswarm_min"] {
            if set("formation", key) && flat {
                let why = match self.shape {
                    ShapeKind::Custom(_) => "a custom shape is one formation".to_string(),
                    _ if self.count <= EXACT_MAX => format!(
                        "a swarm of {} flies one formation (subswarms from {} UAVs)",
                        self.count,
                        EXACT_MAX + 1
                    ),
                    _ => "the swarm flies one flat formation".to_string(),
                };
                say(&format!("formation.{key}"), why);
            }
        }
        if p.coordination == Coordination::Centralised {
            for key in ["error_horizon", "agreement_window"] {
                if set("params", key) {
                    say(
                        &format!("params.{key}"),
                        "read only under coordination = \"distributed\"".to_string(),
                    );
                }
            }
        }
        if set("params", "resilient_f") && !p.resilient {
            say(
                "params.resilient_f",
                "read only with resilient = true".to_string(),
            );
        }
        idle
    }
}

#[cfg(test)]
mod tests {
    use crate::scenario::Scenario;

    const BASE: &str = r#"
name = "idle"
[swarm]
count = 3
spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }
[target]
position = [20.0, 20.0, 5.0]
"#;

    fn keys(extra: &str) -> Vec<String> {
        let s = Scenario::from_toml_str(&format!("{BASE}{extra}"), "idle.toml").unwrap();
        s.idle_keys().into_iter().map(|e| e.key).collect()
    }

    #[test]
    fn a_key_that_does_nothing_for_the_swarm_is_named_and_one_that_counts_is_not() {
        assert!(keys("").is_empty());
        let all = "[formation]\nfour = \"square\"\nsubswarm = 8\n\
                   [params]\nerror_horizon = 4\nagreement_window = 6\nresilient_f = 1\n";
        assert_eq!(
            keys(all),
            [
                "formation.four",
                "formation.subswarm",
                "params.error_horizon",
                "params.agreement_window",
                "params.resilient_f"
            ]
        );
        // Each counts where the swarm reads it.
        let counted = "[formation]\nfour = \"square\"\n[params]\ncoordination = \"distributed\"\n\
                       error_horizon = 4\nagreement_window = 6\nresilient = true\nresilient_f = 1\n";
        let five = format!("{BASE}{counted}").replace("count = 3", "count = 5");
        let s = Scenario::from_toml_str(&five, "idle.toml").unwrap();
        assert!(s.idle_keys().is_empty(), "{:?}", s.idle_keys());
        // The file is named, as an error names it.
        let s = Scenario::from_toml_str(&format!("{BASE}[params]\nresilient_f = 2\n"), "f.toml");
        let idle = s.unwrap().idle_keys();
        assert_eq!(
            idle[0].to_string(),
            "f.toml: params.resilient_f: read only with resilient = true"
        );
    }
}
