//! The condition an imported file was recorded in, read from its name: rules of file-name
//! patterns and conditions, built in for the lab's layouts (`condition-map.toml`) and replaced by
//! a TOML file of the same shape (`import --conditions FILE`).

use crate::config::{ConfigError, Definition, Doc};
use crate::protocol::Condition;
use serde::Deserialize;

const BUILTIN: &str = include_str!("condition-map.toml");
/// Most rules in one map, and the longest pattern.
const MAX_RULES: usize = 1000;
const MAX_PATTERN: usize = 200;

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConditionMap {
    #[serde(default)]
    pub description: Option<String>,
    #[serde(default)]
    pub map: Vec<ConditionRule>,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConditionRule {
    /// A file name with `*` (any characters) and `?` (one character).
    pub pattern: String,
    pub condition: Condition,
}

impl Definition for ConditionMap {
    const FIELDS: &'static [&'static str] = &["description", "map", "pattern", "condition"];

    fn check(&self, doc: &Doc) -> Result<(), ConfigError> {
        if self.map.len() > MAX_RULES {
            return Err(doc.error(&crate::toml_path!("map"), format!("at most {MAX_RULES} rules")));
        }
        for (i, rule) in self.map.iter().enumerate() {
            if rule.pattern.is_empty() || rule.pattern.len() > MAX_PATTERN || rule.pattern.contains('/') {
                return Err(doc.error(
                    &crate::toml_path!("map", i, "pattern"),
                    format!("a file name pattern of 1 to {MAX_PATTERN} characters, without `/`"),
                ));
            }
        }
        Ok(())
    }
}

impl ConditionMap {
    /// The lab's layouts.
    pub fn builtin() -> ConditionMap {
        ConditionMap::parse("src/session/condition-map.toml", BUILTIN).expect("the built-in condition map parses")
    }

    /// The condition of the first rule whose pattern matches `file_name`.
    pub fn condition_of(&self, file_name: &str) -> Option<Condition> {
        self.map.iter().find(|r| wildcard(&r.pattern, file_name)).map(|r| r.condition)
    }
}

/// Whether `name` matches `pattern` (`*` any run of characters, `?` one character).
pub fn wildcard(pattern: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    // Greedy matching with one backtrack point: linear in practice, never exponential.
    let (mut i, mut j, mut star, mut mark) = (0, 0, None, 0);
    while j < n.len() {
        if i < p.len() && (p[i] == '?' || p[i] == n[j]) {
            i += 1;
            j += 1;
        } else if i < p.len() && p[i] == '*' {
            star = Some(i);
            mark = j;
            i += 1;
        } else if let Some(s) = star {
            i = s + 1;
            mark += 1;
            j = mark;
        } else {
            return false;
        }
    }
    p[i..].iter().all(|c| *c == '*')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lab_file_names_map_to_posture_and_motor() {
        let map = ConditionMap::builtin();
        let of = |n: &str| map.condition_of(n).map(|c| c.name());
        assert_eq!(of("p9_static_resting.csv"), Some("resting/motor-off"));
        assert_eq!(of("p9_motor_hanging.csv"), Some("hanging/motor-on"));
        assert_eq!(of("s2_motor_unsupported.csv"), Some("unsupported/motor-on"));
        assert_eq!(of("p9_open_only.csv"), Some("open-only"));
        assert_eq!(of("p9_arm_movement_2.csv"), Some("arm-movement-2"));
        assert_eq!(of("p7_131.csv"), None, "the older codes are not interpreted");
        assert!(map.condition_of("p9_motor_hanging.csv").unwrap().motor_on(), "motor-on stays motor-on");
        assert!(!map.condition_of("p9_static_hanging.csv").unwrap().motor_on());
        assert!(map.condition_of("p9_motor_unsupported.csv").unwrap().arm_raised());
    }

    #[test]
    fn wildcards_match_whole_names() {
        assert!(wildcard("*_131*.csv", "p7_131.csv"));
        assert!(wildcard("p?_*", "p7_x"));
        assert!(!wildcard("*_131.csv", "p7_1311.csv"));
        assert!(wildcard("*", ""));
        assert!(!wildcard("a*b", "a"));
        assert!(wildcard("**a**b**", "xxaxxbxx"));
        assert!(!wildcard(&"*a".repeat(50), &"a".repeat(30)), "no exponential blow-up");
    }

    #[test]
    fn a_map_file_names_its_bad_line() {
        let err =
            ConditionMap::parse("m.toml", "[[map]]\npattern = \"*_x.csv\"\ncondition = \"Resting\"\n").unwrap_err();
        let text = err.to_string();
        assert!(text.contains("m.toml") && text.contains('3'), "{text}");
        let err = ConditionMap::parse("m.toml", "[[map]]\npattern = \"a/b\"\ncondition = \"x\"\n").unwrap_err();
        assert!(err.to_string().contains("pattern"), "{err}");
    }
}
