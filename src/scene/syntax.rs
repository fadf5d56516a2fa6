//! Wording of RON syntax and type errors. ron reports an error code and a position; this
//! adds what a user needs to fix the scene: the field the error is in (from the
//! [`locate`](super::locate) scanner), the text found there, the bracket left open and,
//! for a misspelt field or variant, the nearest correct name. ron's internal type names
//! (`WormSpec`) are replaced by field paths (`worms[0]`).

use super::locate::{Context, Position, context_at, is_word_char, offset_of};
use ron::error::{Error, SpannedError};

/// A position after any text.
const END: Position = Position {
    line: usize::MAX,
    column: usize::MAX,
};

/// Longest excerpt of the offending text quoted in a message, in characters.
const MAX_EXCERPT: usize = 40;

/// The message for `error` in `text` (without the file:line:col, which the caller adds).
pub(super) fn describe(text: &str, error: &SpannedError) -> String {
    let at = Position {
        line: error.span.start.line,
        column: error.span.start.col,
    };
    // At the end of the file, what matters is the bracket still open there, wherever
    // ron places the error.
    let context = match error.code {
        Error::Eof => context_at(text, END),
        _ => context_at(text, at),
    };
    let found = Excerpt::at(text, at);
    let value = subject(&context.value);
    let container = subject(&context.container);
    match &error.code {
        Error::NoSuchStructField {
            expected,
            found: name,
            ..
        } => format!(
            "{container}: unknown field `{name}`{}; the fields here are {}",
            suggestion(name, expected),
            one_of(expected)
        ),
        Error::NoSuchEnumVariant {
            expected,
            found: name,
            ..
        } => format!(
            "{value}: unknown variant `{name}`{}; expected {}",
            suggestion(name, expected),
            one_of(expected)
        ),
        Error::MissingStructField { field, .. } => match context.opened {
            Some((bracket, opened)) => format!(
                "{container}: the required field `{field}` is missing from the `{bracket}` \
                 opened at line {}, column {}",
                opened.line, opened.column
            ),
            None => format!("{container}: the required field `{field}` is missing"),
        },
        Error::DuplicateStructField { field, .. } => {
            format!("{container}: the field `{field}` is given twice")
        }
        Error::ExpectedStructLikeEnd | Error::ExpectedOptionEnd => unclosed(&context, ')', &found),
        Error::ExpectedArrayEnd => unclosed(&context, ']', &found),
        Error::ExpectedMapEnd => unclosed(&context, '}', &found),
        Error::Eof => match context.opened {
            Some((bracket, opened)) => format!(
                "the file ends inside the `{bracket}` opened at line {}, column {} \
                 ({container}): a closing bracket is missing",
                opened.line, opened.column
            ),
            None => "the file ends before the scene does".to_string(),
        },
        Error::ExpectedComma if found.splits_number => {
            format!("{value}: expected a whole number, found {found}")
        }
        Error::ExpectedComma => {
            format!("{value}: expected `,` between two entries, found {found}")
        }
        Error::ExpectedFloat => format!("{value}: expected a number, found {found}"),
        Error::ExpectedInteger => {
            format!("{value}: expected a whole number, found {found}")
        }
        Error::IntegerOutOfBounds => format!(
            "{value}: {found} is out of range for a whole number (0 to {})",
            usize::MAX
        ),
        Error::ExpectedBoolean => {
            format!("{value}: expected `true` or `false`, found {found}")
        }
        Error::ExpectedString | Error::ExpectedStringEnd => {
            format!("{value}: expected a string in double quotes, found {found}",)
        }
        Error::ExpectedStructLike | Error::ExpectedNamedStructLike(_) => {
            format!("{value}: expected `(`, found {found}")
        }
        Error::ExpectedArray => format!("{value}: expected a list `[..]`, found {found}"),
        Error::ExpectedIdentifier => format!("{value}: expected a name, found {found}"),
        Error::UnexpectedChar(c) => format!("{value}: unexpected character {c:?}"),
        Error::TrailingCharacters => {
            format!("unexpected text after the end of the scene, found {found}",)
        }
        Error::ExceededRecursionLimit => format!(
            "{value}: brackets are nested deeper than ron reads ({} levels)",
            ron::Options::default()
                .recursion_limit
                .unwrap_or(usize::MAX)
        ),
        Error::UnclosedBlockComment => {
            "a `/*` comment is not closed before the end of the file".to_string()
        }
        Error::InvalidValueForType {
            expected,
            found: what,
        } => format!("{value}: expected {expected}, found {what}"),
        other => format!("{value}: {other} (at {found})"),
    }
}

/// A path as the subject of a message; the top level is "the scene".
fn subject(path: &str) -> &str {
    if path.is_empty() { "the scene" } else { path }
}

/// "expected `)` to close the `(` opened at line 7, column 23", naming what was found.
fn unclosed(context: &Context, closing: char, found: &Excerpt) -> String {
    let value = subject(&context.value);
    match context.opened {
        Some((bracket, opened)) => format!(
            "{value}: expected `{closing}` to close the `{bracket}` opened at line {}, \
             column {}, found {found}",
            opened.line, opened.column
        ),
        None => format!("{value}: expected `{closing}`, found {found}"),
    }
}

/// "`a`, `b` or `c`".
fn one_of(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    match quoted.split_last() {
        None => "nothing".to_string(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
    }
}

/// " (did you mean `x`?)" for the closest of `names` to `name`, if it is close.
fn suggestion(name: &str, names: &[&str]) -> String {
    names
        .iter()
        .map(|candidate| (edit_distance(name, candidate), candidate))
        .min()
        .filter(|(distance, candidate)| *distance <= (candidate.len() / 3).max(2))
        .map(|(_, candidate)| format!(" (did you mean `{candidate}`?)"))
        .unwrap_or_default()
}

/// Levenshtein distance, in characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substituted = diagonal + usize::from(ca != *cb);
            diagonal = row[j + 1];
            row[j + 1] = substituted.min(row[j] + 1).min(diagonal + 1);
        }
    }
    row[b.len()]
}

/// The text at an error position: the whole word or string literal around it, shown
/// in backticks (or as "the end of the file").
struct Excerpt {
    /// The text; empty at the end of the file.
    text: String,
    /// The position falls inside a number (ron read `15` of `15.5` and stopped).
    splits_number: bool,
}

impl Excerpt {
    fn at(text: &str, at: Position) -> Self {
        let chars: Vec<char> = text.chars().collect();
        let next_token = char_offset(text, at)
            .and_then(|offset| (offset..chars.len()).find(|&k| !chars[k].is_whitespace()));
        let Some(offset) = next_token else {
            return Self {
                text: String::new(),
                splits_number: false,
            };
        };
        let (start, end) = match chars[offset] {
            '"' => {
                let end = match chars[offset + 1..]
                    .iter()
                    .position(|&c| c == '"' || c == '\n')
                {
                    Some(k) if chars[offset + 1 + k] == '"' => offset + 2 + k,
                    Some(k) => offset + 1 + k,
                    None => chars.len(),
                };
                (offset, end)
            }
            c if is_word_char(c) => {
                let start = chars[..offset]
                    .iter()
                    .rposition(|&c| !is_word_char(c))
                    .map_or(0, |k| k + 1);
                let end = chars[offset..]
                    .iter()
                    .position(|&c| !is_word_char(c))
                    .map_or(chars.len(), |k| offset + k);
                (start, end)
            }
            _ => (offset, offset + 1),
        };
        let word: String = chars[start..end].iter().collect();
        let splits_number =
            start < offset && chars[offset - 1].is_ascii_digit() && word.parse::<f64>().is_ok();
        let mut excerpt: String = word.chars().take(MAX_EXCERPT).collect();
        if word.chars().count() > MAX_EXCERPT {
            excerpt.push_str("...");
        }
        Self {
            text: excerpt,
            splits_number,
        }
    }
}

impl std::fmt::Display for Excerpt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.text.is_empty() {
            f.write_str("the end of the file")
        } else {
            write!(f, "`{}`", self.text)
        }
    }
}

/// The character index of a 1-based line and column, if it is inside the text.
fn char_offset(text: &str, at: Position) -> Option<usize> {
    offset_of(text, at).map(|offset| text[..offset].chars().count())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_near_names_only() {
        let fields = ["beads", "bead_radius", "link_length"];
        assert_eq!(
            suggestion("bead_radus", &fields),
            " (did you mean `bead_radius`?)"
        );
        assert_eq!(suggestion("viscosity", &fields), "");
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(one_of(&["LocalDrag", "Rpy"]), "`LocalDrag` or `Rpy`");
    }

    #[test]
    fn excerpts_take_the_whole_word_or_string() {
        let text = "(a: 15.5,\n b: \"one\", c: )";
        let splits = Excerpt::at(text, Position { line: 1, column: 7 });
        assert_eq!((splits.text.as_str(), splits.splits_number), ("15.5", true));
        let string = Excerpt::at(text, Position { line: 2, column: 5 });
        assert_eq!(string.text, "\"one\"");
        assert_eq!(
            Excerpt::at(
                text,
                Position {
                    line: 2,
                    column: 15
                }
            )
            .text,
            ")"
        );
        assert_eq!(
            Excerpt::at(
                text,
                Position {
                    line: 1,
                    column: 10
                }
            )
            .text,
            "b"
        );
        let end = Excerpt::at(text, Position { line: 3, column: 1 });
        assert_eq!(end.to_string(), "the end of the file");
        assert_eq!(string.to_string(), "`\"one\"`");
        let unclosed = Excerpt::at("(name: \"ab\n", Position { line: 1, column: 8 });
        assert_eq!(unclosed.text, "\"ab");
        assert_eq!(
            Excerpt::at(
                text,
                Position {
                    line: 1,
                    column: 90
                }
            )
            .text,
            ""
        );
    }
}
