//! Text for other formats and for people: XML escaping (the SVG figures, the XDF header) and
//! the "did you mean" match for a mistyped name.

/// Text and attribute values escaped for XML; control characters XML cannot hold become spaces
/// (a subject's note or a file name may carry any of them).
pub fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// The candidate nearest to `name` by edit distance (Levenshtein, in characters), if it is
/// plausibly a typo: at most a third of the longer name wrong, and at least 2 allowed.
pub fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (strsim::levenshtein(name, c), c))
        .filter(|(d, c)| *d <= (c.chars().count().max(name.chars().count()) / 3).max(2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// User input as a message may show it: control characters (escape sequences, newlines) are
/// written as escapes, so they cannot redraw a terminal or fake a line, and past
/// [`SHOWN_CHARS`] characters the rest is cut with a count.
pub fn escape_control(s: &str) -> String {
    let mut out = String::new();
    for (n, c) in s.chars().enumerate() {
        if n == SHOWN_CHARS {
            out += &format!("… ({} more characters)", s.chars().count() - n);
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// The most characters of user input a message shows.
pub const SHOWN_CHARS: usize = 120;

/// `1 episode`, `3 episodes`.
pub fn count(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_in_user_input_are_shown_escaped_and_long_input_is_cut() {
        assert_eq!(escape_control("open\u{1b}[2J\nclose"), "open\\u{1b}[2J\\nclose");
        assert_eq!(escape_control("plain name"), "plain name");
        let long = "x".repeat(5000);
        let shown = escape_control(&long);
        assert!(shown.starts_with(&"x".repeat(SHOWN_CHARS)) && shown.ends_with("(4880 more characters)"), "{shown}");
    }

    #[test]
    fn xml_text_is_escaped_and_control_characters_become_spaces() {
        assert_eq!(xml_escape("a<b & \"c\" 'd'>"), "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;");
        assert_eq!(xml_escape("x\u{1}y\tz\u{FFFE}"), "x y\tz ");
    }

    #[test]
    fn the_closest_name_is_a_plausible_typo_or_none() {
        assert_eq!(closest("subjet", ["subject", "session", "day"]), Some("subject"));
        assert_eq!(closest("cue_secnds", ["cue_seconds", "rounds"]), Some("cue_seconds"));
        assert_eq!(closest("xyz", ["subject", "session"]), None);
    }
}
