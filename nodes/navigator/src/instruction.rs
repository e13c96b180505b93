//! What a received instruction means: stop at once, or a task (cleaned, with notes on what was
//! odd about it).

/// Words that stop the robot at once (any case, surrounding punctuation ignored).
pub const STOP_WORDS: &[&str] = &["stop", "cancel", "halt"];

/// Longest instruction kept, in characters (the KG's own limit, `ste_kg::retrieval`); the text
/// encoder further reads at most [`ENCODER_MAX_TOKENS`] tokens.
pub const MAX_CHARS: usize = 1000;

/// The sentence encoder's token limit (all-MiniLM-L6-v2 as sentence-transformers runs it).
pub const ENCODER_MAX_TOKENS: usize = 256;

/// A classified instruction.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Stop now: "stop", "cancel", "halt" or an empty string. The text says which.
    Stop(String),
    /// Navigate: the cleaned text, and what was changed or noticed (for the log and status).
    Go {
        /// Cleaned instruction (control characters replaced, whitespace collapsed, cut).
        text: String,
        /// Notes such as "control characters replaced" (empty for a plain instruction).
        notes: Vec<String>,
    },
}

/// Classifies and cleans one instruction.
pub fn classify(raw: &str) -> Command {
    let mut notes = Vec::new();
    let controls = raw.chars().filter(|c| c.is_control()).count();
    let spaced: String = raw
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    let mut text = spaced.split_whitespace().collect::<Vec<_>>().join(" ");
    if controls > 0 {
        notes.push(format!("{controls} control characters replaced by spaces"));
    }
    let bare: String = text
        .chars()
        .filter(|c| c.is_alphanumeric())
        .flat_map(char::to_lowercase)
        .collect();
    if bare.is_empty() && !text.chars().any(char::is_alphanumeric) {
        return Command::Stop(if raw.is_empty() {
            "empty instruction".into()
        } else {
            format!("instruction without words ({:?})", truncate(raw, 40))
        });
    }
    if STOP_WORDS.contains(&bare.as_str()) {
        return Command::Stop(format!("\"{}\" received", truncate(&text, 40)));
    }
    if !text.is_ascii() {
        let n = text.chars().filter(|c| !c.is_ascii()).count();
        notes.push(format!("{n} non-ASCII characters (kept)"));
    }
    let chars = text.chars().count();
    if chars > MAX_CHARS {
        let cut: String = text.chars().take(MAX_CHARS).collect();
        let cut = match cut.rfind(' ') {
            Some(p) if p > 0 => cut[..p].to_string(),
            _ => cut,
        };
        notes.push(format!(
            "{chars} characters cut to {} at a word boundary",
            cut.chars().count()
        ));
        text = cut;
    }
    // A word piece tokenizer makes at least one token per word and punctuation mark.
    let words = text.split(' ').count();
    if words + 2 > ENCODER_MAX_TOKENS {
        notes.push(format!(
            "{words} words: the text encoder reads only its first {ENCODER_MAX_TOKENS} tokens"
        ));
    }
    Command::Go { text, notes }
}

/// At most `n` characters of `s`, with an ellipsis when cut.
pub fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(n).collect();
        t.push('…');
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_stop(s: &str) -> bool {
        matches!(classify(s), Command::Stop(_))
    }

    #[test]
    fn stop_words_in_any_case_and_punctuation() {
        for s in [
            "stop", "STOP", "Stop!", " halt. ", "Cancel?!", "", "   ", "\n", "...", "HaLt",
        ] {
            assert!(is_stop(s), "{s:?} must stop");
        }
        for s in [
            "stop by the kitchen",
            "don't stop",
            "halting problem",
            "find water",
        ] {
            assert!(!is_stop(s), "{s:?} is a task");
        }
    }

    #[test]
    fn odd_text_is_cleaned_and_noted() {
        let Command::Go { text, notes } = classify("find\u{7}the\twater\u{0}") else {
            panic!("a task")
        };
        assert_eq!(text, "find the water");
        assert!(notes[0].contains("3 control characters"), "{notes:?}");
        let Command::Go { text, notes } = classify("trouve l'eau, s'il te plaît") else {
            panic!("a task")
        };
        assert!(text.ends_with("plaît"));
        assert!(notes.iter().any(|n| n.contains("non-ASCII")));
        let long = "water ".repeat(400);
        let Command::Go { text, notes } = classify(&long) else {
            panic!("a task")
        };
        assert!(text.chars().count() <= MAX_CHARS);
        assert!(text.ends_with("water"));
        assert!(notes.iter().any(|n| n.contains("cut")), "{notes:?}");
        let many = "a, ".repeat(300);
        let Command::Go { notes, .. } = classify(&many) else {
            panic!("a task")
        };
        assert!(notes.iter().any(|n| n.contains("256 tokens")), "{notes:?}");
    }
}
