//! `--set FIELD=VALUE` overrides, applied as edits of the scene text before it is parsed:
//! a field written in the file has its value replaced (the span comes from the
//! [`locate`](super::locate) scanner), a field left at its default is inserted as
//! `field: VALUE,` into its enclosing struct, and a path ending in a variant name
//! (`worms[0].bending.WormNumber=15.1`) writes `bending: WormNumber(15.1)`. The edited
//! text is the scene: it is resolved, stored in the output metadata and the checkpoint.
//! [`Edits`] maps positions in the edited text back to the file, so that an error inside
//! an overridden value names its `--set` argument and every other error its file:line:col.

use super::locate::{Position, SourceMap, offset_of, position_of};
use super::{ResolvedScene, SceneError};
use std::fmt;
use std::path::Path;
use thiserror::Error;

/// One step of a field path: a field (or variant) name, or a list or tuple index.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Segment {
    Name(String),
    Index(usize),
}

/// A field path as `--set` takes it: `worms[0].gait.frequency` or `worms.0.gait.frequency`,
/// optionally ending in a variant name (`worms[0].bending.WormNumber`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldPath {
    segments: Vec<Segment>,
}

impl FieldPath {
    /// Parse a path; the error says what is wrong with it.
    pub fn parse(text: &str) -> Result<Self, String> {
        if text.trim().is_empty() {
            return Err("the field path is empty".into());
        }
        let mut segments = Vec::new();
        for part in text.split('.') {
            let (name, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
            if name.chars().all(|c| c.is_ascii_digit()) && !name.is_empty() {
                segments.push(Segment::Index(parse_index(name, text)?));
            } else if is_identifier(name) {
                segments.push(Segment::Name(name.to_string()));
            } else {
                return Err(format!(
                    "`{text}`: `{part}` is not a field name or an index (paths look like \
                     `worms[0].gait.frequency` or `worms.0.gait.frequency`)"
                ));
            }
            while let Some(inner) = rest.strip_prefix('[') {
                let close = inner
                    .find(']')
                    .ok_or_else(|| format!("`{text}`: `[` without `]`"))?;
                segments.push(Segment::Index(parse_index(&inner[..close], text)?));
                rest = &inner[close + 1..];
            }
            if !rest.is_empty() {
                return Err(format!("`{text}`: unexpected `{rest}` after an index"));
            }
        }
        if matches!(segments.first(), Some(Segment::Index(_))) {
            return Err(format!("`{text}`: a path starts with a field name"));
        }
        Ok(Self { segments })
    }

    /// The path as error messages write it: `worms[0].gait.frequency`.
    pub fn canonical(&self) -> String {
        let mut text = String::new();
        for segment in &self.segments {
            match segment {
                Segment::Name(name) if text.is_empty() => text.push_str(name),
                Segment::Name(name) => {
                    text.push('.');
                    text.push_str(name);
                }
                Segment::Index(index) => text.push_str(&format!("[{index}]")),
            }
        }
        text
    }

    /// The path with every step after a dot, `worms.0.gait.frequency`: no glob
    /// characters, so it can name a directory that glob patterns pass through.
    pub fn dotted(&self) -> String {
        let parts: Vec<String> = self
            .segments
            .iter()
            .map(|s| match s {
                Segment::Name(name) => name.clone(),
                Segment::Index(index) => index.to_string(),
            })
            .collect();
        parts.join(".")
    }

    /// The field written in the scene and, for a path ending in a variant name, that
    /// variant: `worms[0].bending.WormNumber` is the field `worms[0].bending`.
    fn target(&self) -> (FieldPath, Option<&str>) {
        match self.segments.split_last() {
            Some((Segment::Name(name), parent))
                if !parent.is_empty() && name.starts_with(|c: char| c.is_ascii_uppercase()) =>
            {
                (
                    FieldPath {
                        segments: parent.to_vec(),
                    },
                    Some(name),
                )
            }
            _ => (self.clone(), None),
        }
    }

    /// The enclosing path and the last step's field name, if the last step is a name.
    fn parent_and_name(&self) -> Option<(FieldPath, &str)> {
        match self.segments.split_last()? {
            (Segment::Name(name), parent) => Some((
                FieldPath {
                    segments: parent.to_vec(),
                },
                name,
            )),
            (Segment::Index(_), _) => None,
        }
    }

    /// The first prefix of the path that `map` does not find written.
    fn first_unwritten(&self, map: &SourceMap) -> FieldPath {
        (1..=self.segments.len())
            .map(|n| FieldPath {
                segments: self.segments[..n].to_vec(),
            })
            .find(|prefix| map.span(&prefix.canonical()).is_none())
            .unwrap_or_else(|| self.clone())
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.canonical())
    }
}

fn parse_index(digits: &str, path: &str) -> Result<usize, String> {
    digits
        .parse()
        .map_err(|_| format!("`{path}`: `{digits}` is not an index (a whole number)"))
}

fn is_identifier(name: &str) -> bool {
    name.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// One `--set FIELD=VALUE`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Override {
    /// The field (possibly ending in a variant name).
    pub field: FieldPath,
    /// The value, RON text.
    pub value: String,
}

impl Override {
    /// Parse `FIELD=VALUE` (split at the first `=`).
    pub fn parse(argument: &str) -> Result<Self, OverrideError> {
        let malformed = |reason: String| OverrideError::Malformed {
            argument: argument.to_string(),
            reason,
        };
        let (field, value) = argument.split_once('=').ok_or_else(|| {
            malformed("expected FIELD=VALUE, e.g. worms[0].gait.frequency=2.0".into())
        })?;
        Self::new(field, value).map_err(malformed)
    }

    /// The override of `field` (a path as [`FieldPath::parse`] takes it) by `value`.
    pub fn new(field: &str, value: &str) -> Result<Self, String> {
        let field = FieldPath::parse(field)?;
        let value = value.trim();
        if value.is_empty() {
            return Err(format!("no value after `{field}=`"));
        }
        check_one_value(value)?;
        Ok(Self {
            field,
            value: value.to_string(),
        })
    }

    /// The argument as `--set` takes it, with the path in its canonical form.
    pub fn argument(&self) -> String {
        format!("{}={}", self.field, self.value)
    }

    /// The value written into the scene: `Variant(VALUE)` for a path ending in a variant.
    fn written_value(&self) -> String {
        match self.field.target().1 {
            Some(variant) => format!("{variant}({})", self.value),
            None => self.value.clone(),
        }
    }
}

/// Refuse a `--set` value that is not exactly one RON value: the value is spliced into
/// the scene text, so trailing text (`2.0), beads: (3`) or a line comment (`2.0 // x`,
/// which would swallow the rest of its line in the scene) could set other fields.
fn check_one_value(value: &str) -> Result<(), String> {
    if let Err(e) = ron::from_str::<ron::Value>(value) {
        return Err(format!(
            "`{value}` is not one RON value ({}); a --set sets one field to one value",
            e.code
        ));
    }
    let mut previous = None;
    for (i, c) in unquoted_chars(value) {
        if (c == '/' || c == '*') && previous == Some((i.wrapping_sub(1), '/')) {
            return Err(format!("`{value}` holds a comment; give the value alone"));
        }
        previous = Some((i, c));
    }
    Ok(())
}

/// The characters of RON text outside its string literals (quotes included in what is
/// skipped), with their byte offsets: what a scan for punctuation may look at.
pub fn unquoted_chars(text: &str) -> impl Iterator<Item = (usize, char)> + '_ {
    let (mut in_string, mut escaped) = (false, false);
    text.char_indices().filter(move |&(_, c)| {
        if in_string {
            match c {
                _ if escaped => escaped = false,
                '\\' => escaped = true,
                '"' => in_string = false,
                _ => {}
            }
            false
        } else if c == '"' {
            in_string = true;
            false
        } else {
            true
        }
    })
}

/// Why overrides could not be applied, or the scene they make does not load.
#[derive(Debug, Error)]
pub enum OverrideError {
    /// `--set` without `=`, with an empty or malformed path or an empty value.
    #[error("--set {argument}: {reason}")]
    Malformed { argument: String, reason: String },
    /// The field's enclosing struct or list element is not written in the file.
    #[error(
        "--set {argument}: `{missing}` is not written in {file}, so there is nowhere to put \
         `{field}`; write `{missing}` in the scene, or set it whole with --set {missing}=.."
    )]
    Unwritten {
        argument: String,
        file: String,
        field: String,
        missing: String,
    },
    /// The edited scene does not parse, and the error lies inside an overridden value.
    #[error("--set {argument}: {message}")]
    InValue { argument: String, message: String },
    /// The edited scene does not load, for a reason outside the overridden values.
    #[error("{0}")]
    Scene(#[from] SceneError),
}

/// One applied edit, in the coordinates of the text it was applied to.
#[derive(Debug, Clone)]
struct Edit {
    start: usize,
    removed: usize,
    inserted: usize,
    argument: String,
}

/// What overrides did to a scene text: maps positions in the edited text back to the
/// file or to the `--set` argument whose value holds them. Empty when nothing was edited.
#[derive(Debug, Clone, Default)]
pub struct Edits {
    original: String,
    edited: String,
    applied: Vec<Edit>,
}

/// Where a position in an edited scene text comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin<'a> {
    /// This line and column of the file.
    File(Position),
    /// The value of this `--set` argument.
    Set(&'a str),
}

impl Edits {
    /// Where `at`, a position in the edited text, comes from.
    pub fn origin(&self, at: Position) -> Origin<'_> {
        if self.applied.is_empty() {
            return Origin::File(at);
        }
        let mut offset = offset_of(&self.edited, at).unwrap_or(self.edited.len());
        for edit in self.applied.iter().rev() {
            if (edit.start..edit.start + edit.inserted).contains(&offset) {
                return Origin::Set(&edit.argument);
            }
            if offset >= edit.start + edit.inserted {
                offset = offset - edit.inserted + edit.removed;
            }
        }
        Origin::File(position_of(&self.original, offset))
    }

    /// `file:line:col` of `at` in the file, or `--set ARGUMENT`.
    pub fn describe(&self, file: &str, at: Position) -> String {
        match self.origin(at) {
            Origin::File(p) => format!("{file}:{}:{}", p.line, p.column),
            Origin::Set(argument) => format!("--set {argument}"),
        }
    }
}

/// Apply `overrides` in order to the scene `text` from `file`; returns the edited text
/// and its [`Edits`].
pub fn apply(
    text: &str,
    file: &str,
    overrides: &[Override],
) -> Result<(String, Edits), OverrideError> {
    let mut edited = text.to_string();
    let mut applied = Vec::with_capacity(overrides.len());
    for o in overrides {
        let map = SourceMap::scan(&edited);
        let (target, _) = o.field.target();
        let value = o.written_value();
        let (start, removed, replacement) = match map.span(&target.canonical()) {
            Some(span) => (
                span.entry,
                span.value.end - span.entry,
                format!("{}{value}", &edited[span.entry..span.value.start]),
            ),
            None => {
                let body = target.parent_and_name().and_then(|(parent, name)| {
                    map.struct_body(&parent.canonical())
                        .map(|at| (at, format!("{name}: {value}, ")))
                });
                let Some((at, insertion)) = body else {
                    return Err(OverrideError::Unwritten {
                        argument: o.argument(),
                        file: file.to_string(),
                        field: target.canonical(),
                        missing: target.first_unwritten(&map).canonical(),
                    });
                };
                (at, 0, insertion)
            }
        };
        edited.replace_range(start..start + removed, &replacement);
        applied.push(Edit {
            start,
            removed,
            inserted: replacement.len(),
            argument: o.argument(),
        });
    }
    let edits = Edits {
        original: text.to_string(),
        edited: edited.clone(),
        applied,
    };
    Ok((edited, edits))
}

/// Apply `overrides` to the scene `text` read from `path`, then parse and resolve it;
/// errors inside an overridden value name its `--set` argument.
pub fn resolve(
    text: &str,
    path: &Path,
    overrides: &[Override],
) -> Result<ResolvedScene, OverrideError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let file = path.display().to_string();
    let (edited, edits) = apply(text, &file, overrides)?;
    let mut source = super::parse(&edited, path).map_err(|e| match e {
        SceneError::Syntax {
            file,
            line,
            column,
            message,
        } => match edits.origin(Position { line, column }) {
            Origin::File(p) => OverrideError::Scene(SceneError::Syntax {
                file,
                line: p.line,
                column: p.column,
                message,
            }),
            Origin::Set(argument) => OverrideError::InValue {
                argument: argument.to_string(),
                message,
            },
        },
        other => OverrideError::Scene(other),
    })?;
    source.edits = edits;
    Ok(super::resolve::resolve(&source)?)
}

/// Read the scene file `path`, apply `overrides` and resolve it.
pub fn load(path: &Path, overrides: &[Override]) -> Result<ResolvedScene, OverrideError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        file: path.display().to_string(),
        source,
    })?;
    resolve(&text, path, overrides)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edit(text: &str, arguments: &[&str]) -> Result<(String, Edits), OverrideError> {
        let overrides: Vec<Override> = arguments
            .iter()
            .map(|a| Override::parse(a).unwrap())
            .collect();
        apply(text, "s.ron", &overrides)
    }

    #[test]
    fn paths_parse_in_both_forms() {
        let bracket = FieldPath::parse("worms[0].bending.WormNumber").unwrap();
        let dotted = FieldPath::parse("worms.0.bending.WormNumber").unwrap();
        assert_eq!(bracket, dotted);
        assert_eq!(dotted.canonical(), "worms[0].bending.WormNumber");
        assert_eq!(bracket.dotted(), "worms.0.bending.WormNumber");
        assert_eq!(bracket.target().0.canonical(), "worms[0].bending");
        assert_eq!(bracket.target().1, Some("WormNumber"));
        for bad in [
            "",
            "worms[x].beads",
            "worms..beads",
            "0.beads",
            "worms[0",
            "a-b",
        ] {
            assert!(FieldPath::parse(bad).is_err(), "{bad}");
        }
        assert!(matches!(
            Override::parse("worms[0].beads"),
            Err(OverrideError::Malformed { .. })
        ));
        assert!(Override::parse("=3").is_err());
        assert!(Override::parse("time.duration=").is_err());
    }

    /// A value is one RON value: a variant, a struct, a list or a string with commas and
    /// comment-like text inside it pass; anything that would reach past the field fails.
    #[test]
    fn a_value_is_exactly_one_ron_value() {
        for good in [
            "time.duration=Periods(2.0)",
            "worms[0].placement=(head: (1.0, 2.0, 0.0), heading_degrees: 5.0)",
            "pillars=[At(center: (5.0, 0.0, 0.0), radius: 1.5)]",
            "name=\"a, b // c\"",
            "worms[0].gait.frequency=inf",
        ] {
            assert!(Override::parse(good).is_ok(), "{good}");
        }
        for bad in [
            "worms[0].gait.frequency=2.0), bending: WormNumber(5.0",
            "worms[0].gait.frequency=2.0, phase: 1.0",
            "worms[0].gait.frequency=2.0 // rest of the line",
            "worms[0].gait.frequency=2.0 /* x */",
            "time.duration=Periods(2.0) Periods(3.0)",
        ] {
            assert!(
                matches!(Override::parse(bad), Err(OverrideError::Malformed { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn replaces_inserts_and_writes_variants() {
        let text = "Scene(\n  worms: [(beads: 15, bending: WormNumber(22.6))],\n  time: (step: Dt(0.1), duration: Time(2.0)),\n)";
        let (edited, edits) = edit(
            text,
            &[
                "worms.0.beads=8",
                "worms[0].bending.Modulus=3.5",
                "worms[0].bead_radius=0.9",
                "time.duration=Periods(1.0)",
            ],
        )
        .unwrap();
        assert_eq!(
            edited,
            "Scene(\n  worms: [(bead_radius: 0.9, beads: 8, bending: Modulus(3.5))],\n  time: (step: Dt(0.1), duration: Periods(1.0)),\n)"
        );
        let at = |needle: &str| position_of(&edited, edited.find(needle).unwrap());
        assert_eq!(
            edits.origin(at("bead_radius")),
            Origin::Set("worms[0].bead_radius=0.9")
        );
        assert_eq!(edits.origin(at("beads:")), Origin::Set("worms[0].beads=8"));
        assert_eq!(
            edits.origin(at("step")),
            Origin::File(Position {
                line: 3,
                column: 10
            })
        );
        let after = edited.find("))],").unwrap() + 4;
        assert_eq!(
            edits.origin(position_of(&edited, after)),
            Origin::File(Position {
                line: 2,
                column: 51
            })
        );
    }

    #[test]
    fn an_unwritten_enclosing_struct_is_an_error() {
        let text = "(worms: [(beads: 2)], time: (step: Dt(0.1), duration: Time(1.0)))";
        match edit(text, &["fluid.viscosity=2.0"]) {
            Err(OverrideError::Unwritten { missing, .. }) => assert_eq!(missing, "fluid"),
            other => panic!("{other:?}"),
        }
        match edit(text, &["worms[1].beads=3"]) {
            Err(OverrideError::Unwritten { missing, .. }) => assert_eq!(missing, "worms[1]"),
            other => panic!("{other:?}"),
        }
        assert!(edit(text, &["fluid=(viscosity: 2.0)"]).is_ok());
    }
}
