//! Maps a field path of a scene (`worms[1].gait.frequency`) back to the line and column
//! where it is written in the RON text, so that semantic errors point at the source the
//! way syntax errors do. It is a small scanner over RON's structure (brackets, field
//! names, list and tuple elements, strings, raw strings, character literals and nested
//! comments), not a second parser: it only has to find where each path starts and, for
//! text edits such as `--set` overrides, the byte span of each written value and where
//! each struct's fields begin. It never fails, takes time linear in the text and maps
//! nothing deeper than [`MAX_DEPTH`] brackets, so it is safe on any input.

use std::collections::HashMap;
use std::ops::Range;

/// A 1-based line and column in the scene text (ordered line first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Position {
    /// 1-based line.
    pub line: usize,
    /// 1-based column (in characters).
    pub column: usize,
}

/// The position of every field path and list element of a RON document; the empty path
/// is the document's first token.
#[derive(Debug, Default, Clone)]
pub struct SourceMap {
    positions: HashMap<String, Position>,
    spans: HashMap<String, Span>,
    bodies: HashMap<String, usize>,
}

/// Where an entry (a `name: value` field or a list or tuple element) is written, in byte
/// offsets into the text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Span {
    /// The start of the entry: its field name, or its value for an element.
    pub entry: usize,
    /// The value, from its first token to the end of its last (comments excluded).
    pub value: Range<usize>,
}

/// The entry being written in an open bracket: its path, where it starts and where its
/// value starts (once a value token has come).
struct Entry {
    path: String,
    start: usize,
    value: Option<usize>,
}

/// Brackets nested deeper than this are not mapped. A scene that parses is far
/// shallower (ron refuses nesting beyond its recursion limit of 128), and paths grow
/// with depth, so mapping arbitrarily deep text would cost time quadratic in its length.
pub const MAX_DEPTH: usize = 256;

/// What an open bracket holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// `[..]`: elements `path[0]`, `path[1]`, ...
    List,
    /// `(..)` before any field name: a tuple `(x, y, z)` or a newtype `Dt(0.1)`. Its
    /// elements are `path[i]`; the first one's contents stay at `path`, so the fields
    /// of `Wave((frequency: 1.0))` are `gait.frequency`.
    Tuple,
    /// `(..)` holding `name: value` fields, the document root, or a `{..}` map.
    Fields,
}

/// Where a syntax error sits in the scene's structure (see [`context_at`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Context {
    /// The path of the value being written there (`worms[0].bead_radius`); empty at the
    /// top level.
    pub value: String,
    /// The path of the innermost open bracket (the struct a field is missing from).
    pub container: String,
    /// That bracket and where it opened; `None` at the top level.
    pub opened: Option<(char, Position)>,
}

/// One open bracket while scanning: its path, what it holds, the next element index,
/// the entry being written and the byte offset just inside the bracket.
struct Frame {
    path: String,
    kind: Kind,
    next_index: usize,
    expecting_element: bool,
    opened: Option<(char, Position)>,
    entry: Option<Entry>,
    inside: usize,
}

impl Frame {
    fn new(path: String, kind: Kind, opened: Option<(char, Position)>, inside: usize) -> Self {
        Self {
            path,
            kind,
            next_index: 0,
            expecting_element: kind != Kind::Fields,
            opened,
            entry: None,
            inside,
        }
    }
}

/// The scanner's cursor, bracket stack and the map being built.
struct Scanner {
    chars: Vec<char>,
    i: usize,
    here: Position,
    /// The byte offset of `i`.
    byte: usize,
    /// The byte offset where the token being read starts.
    token_start: usize,
    /// The byte offset just after the last token that can end a value.
    last_token_end: usize,
    stack: Vec<Frame>,
    /// The path of the value being written right now (after `name:` or an element).
    current: String,
    map: SourceMap,
    /// Stop at the first token at or after this position.
    stop: Option<Position>,
}

/// The structure around `at` in `text`: scans up to the first token at or after `at`
/// (or to the end of the text).
pub fn context_at(text: &str, at: Position) -> Context {
    let mut scanner = Scanner::new(text, Some(at));
    scanner.run();
    let top = scanner.top();
    Context {
        value: scanner.current.clone(),
        container: top.path.clone(),
        opened: top.opened,
    }
}

impl SourceMap {
    /// Scan `text`; never fails (unbalanced or too deeply nested input yields a partial map).
    pub fn scan(text: &str) -> Self {
        let mut scanner = Scanner::new(text, None);
        scanner.run();
        scanner.map
    }

    /// The span of the entry `path`, if it is written.
    pub fn span(&self, path: &str) -> Option<&Span> {
        self.spans.get(path)
    }

    /// The byte offset just inside the opening bracket of the struct (or empty tuple)
    /// written at `path` (`""`: the scene itself), where a field can be inserted.
    pub fn struct_body(&self, path: &str) -> Option<usize> {
        self.bodies.get(path).copied()
    }

    /// Where `path` is written, or where its nearest written ancestor is (at worst the
    /// document's first token); `None` only for a document without tokens.
    pub fn find(&self, path: &str) -> Option<Position> {
        let mut candidate = path;
        loop {
            if let Some(p) = self.positions.get(candidate) {
                return Some(*p);
            }
            if candidate.is_empty() {
                return None;
            }
            candidate = &candidate[..candidate.rfind(['.', '[']).unwrap_or(0)];
        }
    }
}

impl Scanner {
    fn new(text: &str, stop: Option<Position>) -> Self {
        Self {
            chars: text.chars().collect(),
            i: 0,
            here: Position { line: 1, column: 1 },
            byte: 0,
            token_start: 0,
            last_token_end: 0,
            stack: vec![Frame::new(String::new(), Kind::Fields, None, 0)],
            current: String::new(),
            map: SourceMap::default(),
            stop,
        }
    }

    fn peek(&self, ahead: usize) -> Option<char> {
        self.chars.get(self.i + ahead).copied()
    }

    /// Step over one character, keeping line and column.
    fn bump(&mut self) {
        if let Some(c) = self.peek(0) {
            self.i += 1;
            self.byte += c.len_utf8();
            if c == '\n' {
                self.here.line += 1;
                self.here.column = 1;
            } else {
                self.here.column += 1;
            }
        }
    }

    fn bump_while(&mut self, keep_going: impl Fn(char) -> bool) {
        while self.peek(0).is_some_and(&keep_going) {
            self.bump();
        }
    }

    fn run(&mut self) {
        while let Some(c) = self.peek(0) {
            if c.is_whitespace() {
                self.bump();
                continue;
            }
            if c == '/' && matches!(self.peek(1), Some('/' | '*')) {
                self.skip_comment();
                continue;
            }
            let here = self.here;
            if self.stop.is_some_and(|stop| here >= stop) {
                return;
            }
            self.token_start = self.byte;
            self.map.positions.entry(String::new()).or_insert(here);
            match c {
                '"' => {
                    self.element(here);
                    self.skip_string();
                }
                '\'' => {
                    self.element(here);
                    self.skip_char_literal();
                }
                'r' | 'b' if self.raw_string_hashes().is_some() => {
                    self.element(here);
                    self.skip_raw_string();
                }
                '(' | '[' | '{' => {
                    self.element(here);
                    if self.stack.len() > MAX_DEPTH {
                        return;
                    }
                    let kind = match c {
                        '[' => Kind::List,
                        '(' => Kind::Tuple,
                        _ => Kind::Fields,
                    };
                    let inside = self.byte + c.len_utf8();
                    let frame = Frame::new(self.current.clone(), kind, Some((c, here)), inside);
                    self.stack.push(frame);
                    self.bump();
                }
                ')' | ']' | '}' => {
                    self.finish_entry();
                    if self.stack.len() > 1
                        && let Some(frame) = self.stack.pop()
                        && (frame.kind == Kind::Fields || frame.next_index == 0)
                    {
                        self.map.bodies.entry(frame.path).or_insert(frame.inside);
                    }
                    self.current = self.top().path.clone();
                    self.bump();
                }
                ',' => {
                    self.finish_entry();
                    let top = self.top_mut();
                    top.expecting_element = top.kind != Kind::Fields;
                    self.current = self.top().path.clone();
                    self.bump();
                    continue;
                }
                c if is_word_char(c) => self.word(here),
                _ => self.bump(),
            }
            self.last_token_end = self.byte;
        }
    }

    /// Close the entry of the innermost bracket at a `,` or its closing bracket.
    fn finish_entry(&mut self) {
        let end = self.last_token_end;
        if let Some(Entry {
            path,
            start,
            value: Some(value),
        }) = self.top_mut().entry.take()
        {
            self.map.spans.entry(path).or_insert(Span {
                entry: start,
                value: value..end,
            });
        }
    }

    fn top(&self) -> &Frame {
        // The root frame is never popped.
        &self.stack[self.stack.len() - 1]
    }

    fn top_mut(&mut self) -> &mut Frame {
        let last = self.stack.len() - 1;
        &mut self.stack[last]
    }

    /// A word: a field name if a `:` follows (outside lists), otherwise a value
    /// (number, identifier, enum variant).
    fn word(&mut self, here: Position) {
        if self.peek(0) == Some('r') && self.peek(1) == Some('#') {
            // A raw identifier, `r#name`.
            self.bump();
            self.bump();
        }
        let name_start = self.i;
        self.bump_while(is_word_char);
        let name: String = self.chars[name_start..self.i].iter().collect();
        let mut j = self.i;
        while self.chars.get(j).is_some_and(|c| c.is_whitespace()) {
            j += 1;
        }
        let is_field = self.chars.get(j) == Some(&':') && self.top().kind != Kind::List;
        if !is_field || name.is_empty() {
            self.element(here);
            return;
        }
        let start = self.token_start;
        let path = join(&self.top().path, &name);
        let top = self.top_mut();
        top.kind = Kind::Fields;
        top.expecting_element = false;
        top.entry = Some(Entry {
            path: path.clone(),
            start,
            value: None,
        });
        self.current = path;
        self.map
            .positions
            .entry(self.current.clone())
            .or_insert(here);
    }

    /// Record the start of a value token: of the pending field's value, and of an
    /// element if the innermost bracket is awaiting one.
    fn element(&mut self, here: Position) {
        let start = self.token_start;
        let top = self.top_mut();
        if let Some(entry) = top.entry.as_mut().filter(|e| e.value.is_none()) {
            entry.value = Some(start);
        }
        if !top.expecting_element {
            return;
        }
        top.expecting_element = false;
        let index = top.next_index;
        top.next_index += 1;
        let element = format!("{}[{index}]", top.path);
        top.entry = Some(Entry {
            path: element.clone(),
            start,
            value: Some(start),
        });
        let transparent = top.kind == Kind::Tuple && index == 0;
        self.map.positions.entry(element.clone()).or_insert(here);
        if !transparent {
            self.current = element;
        }
    }

    /// `// ...` to the end of the line, or `/* ... */` with nesting, as ron reads them.
    fn skip_comment(&mut self) {
        if self.peek(1) == Some('/') {
            self.bump_while(|c| c != '\n');
            return;
        }
        self.bump();
        self.bump();
        let mut level = 1;
        while level > 0 && self.peek(0).is_some() {
            match (self.peek(0), self.peek(1)) {
                (Some('/'), Some('*')) => {
                    level += 1;
                    self.bump();
                }
                (Some('*'), Some('/')) => {
                    level -= 1;
                    self.bump();
                }
                _ => {}
            }
            self.bump();
        }
    }

    /// `"..."` with backslash escapes.
    fn skip_string(&mut self) {
        self.bump();
        while let Some(c) = self.peek(0) {
            self.bump();
            match c {
                '\\' => self.bump(),
                '"' => return,
                _ => {}
            }
        }
    }

    /// `'c'`, `'\n'`, `'\u{..}'`: at most a few characters up to the closing quote.
    fn skip_char_literal(&mut self) {
        self.bump();
        if self.peek(0) == Some('\\') {
            self.bump();
        }
        self.bump();
        self.bump_while(|c| c != '\'' && c != '\n');
        self.bump();
    }

    /// If a raw string (`r"`, `r#"`, `br##"`, ...) or a byte string (`b"`) starts here,
    /// the number of `#` that will close it.
    fn raw_string_hashes(&self) -> Option<usize> {
        let mut ahead = 0;
        if self.peek(ahead) == Some('b') {
            ahead += 1;
            if self.peek(ahead) == Some('"') {
                return Some(0);
            }
        }
        if self.peek(ahead) != Some('r') {
            return None;
        }
        ahead += 1;
        let mut hashes = 0;
        while self.peek(ahead + hashes) == Some('#') {
            hashes += 1;
        }
        (self.peek(ahead + hashes) == Some('"')).then_some(hashes)
    }

    /// A raw or byte string: no escapes in raw ones, closed by `"` and as many `#`.
    fn skip_raw_string(&mut self) {
        let Some(hashes) = self.raw_string_hashes() else {
            return;
        };
        let raw = self.peek(0) == Some('r') || self.peek(1) == Some('r');
        if !raw {
            self.bump();
            self.skip_string();
            return;
        }
        self.bump_while(|c| c != '"');
        self.bump();
        while self.peek(0).is_some() {
            let closed =
                self.peek(0) == Some('"') && (1..=hashes).all(|k| self.peek(k) == Some('#'));
            self.bump();
            if closed {
                for _ in 0..hashes {
                    self.bump();
                }
                return;
            }
        }
    }
}

/// The byte offset of a 1-based line and column in `text`, if it is inside the text (a
/// line's end counts as inside it).
pub fn offset_of(text: &str, at: Position) -> Option<usize> {
    let mut position = Position { line: 1, column: 1 };
    for (offset, c) in text.char_indices() {
        if position == at {
            return Some(offset);
        }
        if c == '\n' {
            if position.line == at.line {
                return None;
            }
            position.line += 1;
            position.column = 1;
        } else {
            position.column += 1;
        }
    }
    None
}

/// The line and column of byte offset `offset` in `text` (the end of the text if beyond).
pub fn position_of(text: &str, offset: usize) -> Position {
    let mut position = Position { line: 1, column: 1 };
    for c in text
        .char_indices()
        .take_while(|(o, _)| *o < offset)
        .map(|(_, c)| c)
    {
        if c == '\n' {
            position.line += 1;
            position.column = 1;
        } else {
            position.column += 1;
        }
    }
    position
}

/// Characters of a RON word: identifiers and numbers (`-1.5e+3`, `r#type`, `inf`).
pub(super) fn is_word_char(c: char) -> bool {
    c.is_alphanumeric() || matches!(c, '_' | '-' | '.' | '+')
}

fn join(parent: &str, field: &str) -> String {
    if parent.is_empty() {
        field.to_string()
    } else {
        format!("{parent}.{field}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(line: usize, column: usize) -> Option<Position> {
        Some(Position { line, column })
    }

    #[test]
    fn finds_fields_and_list_elements() {
        let text = "Scene(\n  worms: [\n    (beads: 15),\n    (beads: 3, // two\n     bead_radius: -1.0),\n  ],\n  time: (step: Dt(0.1)),\n)";
        let map = SourceMap::scan(text);
        assert_eq!(map.find("worms"), at(2, 3));
        assert_eq!(map.find("worms[0]"), at(3, 5));
        assert_eq!(map.find("worms[1].bead_radius"), at(5, 6));
        assert_eq!(map.find("time.step"), at(7, 10));
        // An unwritten field falls back to its nearest written ancestor.
        assert_eq!(map.find("worms[1].link_length"), at(4, 5));
    }

    #[test]
    fn unwritten_top_level_fields_fall_back_to_the_document() {
        let map = SourceMap::scan("// a scene\n\n  Scene(\n  worms: [],\n)");
        assert_eq!(map.find("output.frame_interval"), at(3, 3));
        assert_eq!(map.find("worms[3].beads"), at(4, 3));
        assert_eq!(
            SourceMap::scan(" // nothing but a comment").find("worms"),
            None
        );
    }

    #[test]
    fn finds_tuple_elements_one_per_line() {
        let text = "(\n  periodic_box: (\n    10.0,\n    -5.0,\n    10.0,\n  ),\n  pillars: [At(center: (1.0, 2.0, 3.0), radius: 0.0)],\n)";
        let map = SourceMap::scan(text);
        assert_eq!(map.find("periodic_box[0]"), at(3, 5));
        assert_eq!(map.find("periodic_box[1]"), at(4, 5));
        assert_eq!(map.find("periodic_box[2]"), at(5, 5));
        assert_eq!(map.find("pillars[0].center[2]"), at(7, 35));
        assert_eq!(map.find("pillars[0].radius"), at(7, 41));
    }

    #[test]
    fn newtype_contents_stay_at_the_field_path() {
        let text =
            "(gait: Wave((\n  frequency: 1.0,\n  phase: 0.5,\n)), bending: Some(Modulus(2.0)))";
        let map = SourceMap::scan(text);
        assert_eq!(map.find("gait.frequency"), at(2, 3));
        assert_eq!(map.find("gait.phase"), at(3, 3));
        assert_eq!(map.find("bending"), at(4, 5));
    }

    #[test]
    fn brackets_in_strings_raw_strings_chars_and_nested_comments_are_not_structure() {
        let text = concat!(
            "(name: \"a(\\\"[\", other: r#\"x\"([\"#, c: '(', d: b\"[\",\n",
            " /* outer /* inner ( */ still [ comment */ r#type: 1,\n",
            " worms: [(beads: 2)],\n",
            ")"
        );
        let map = SourceMap::scan(text);
        assert_eq!(map.find("type"), at(2, 44));
        assert_eq!(map.find("worms[0].beads"), at(3, 11));
    }

    #[test]
    fn context_names_the_value_and_the_open_bracket() {
        let text =
            "Scene(\n  worms: [\n    (beads: 15,\n     bead_radius: \"one\",\n    ),\n  ],\n";
        let value = context_at(
            text,
            Position {
                line: 4,
                column: 19,
            },
        );
        assert_eq!(value.value, "worms[0].bead_radius");
        assert_eq!(value.container, "worms[0]");
        assert_eq!(value.opened, Some(('(', Position { line: 3, column: 5 })));
        let closing = context_at(text, Position { line: 5, column: 5 });
        assert_eq!(closing.container, "worms[0]");
        let end = context_at(
            text,
            Position {
                line: 99,
                column: 1,
            },
        );
        assert_eq!(
            (end.container.as_str(), end.opened),
            ("", Some(('(', at(1, 6).unwrap())))
        );
    }

    #[test]
    fn spans_cover_values_and_bodies_open_after_brackets() {
        let text = "Scene(\n  worms: [(beads: 15, // n\n    bending: WormNumber(22.6)),\n    (beads: 3)],\n  fluid: (),\n  time: (step: Dt(0.1), duration: Time(2.0) /* t */),\n)";
        let map = SourceMap::scan(text);
        let value = |path: &str| {
            let span = map.span(path).unwrap();
            (
                &text[span.entry..span.value.start],
                &text[span.value.clone()],
            )
        };
        assert_eq!(value("worms[0].beads"), ("beads: ", "15"));
        assert_eq!(value("worms[0].bending"), ("bending: ", "WormNumber(22.6)"));
        assert_eq!(value("worms[1]"), ("", "(beads: 3)"));
        assert_eq!(value("time.duration"), ("duration: ", "Time(2.0)"));
        assert_eq!(value("time.step[0]"), ("", "0.1"));
        assert!(map.span("worms[0].gait").is_none());
        let after = |path: &str| &text[map.struct_body(path).unwrap()..][..6];
        assert_eq!(after(""), "\n  wor");
        assert_eq!(after("worms[1]"), "beads:");
        assert_eq!(after("fluid"), "),\n  t");
        assert_eq!(map.struct_body("worms"), None);
    }

    #[test]
    fn offsets_and_positions_convert_both_ways() {
        let text = "(a: \"\u{e9}\",\n b: 1)";
        let b = Position { line: 2, column: 2 };
        let offset = offset_of(text, b).unwrap();
        assert_eq!(&text[offset..offset + 1], "b");
        assert_eq!(position_of(text, offset), b);
        assert_eq!(
            offset_of(
                text,
                Position {
                    line: 1,
                    column: 10
                }
            ),
            None
        );
        assert_eq!(position_of(text, 999), Position { line: 2, column: 7 });
    }

    #[test]
    fn deep_or_unbalanced_text_is_scanned_quickly_and_partially() {
        let deep = format!("(worms: [{}", "[".repeat(200_000));
        let start = std::time::Instant::now();
        let map = SourceMap::scan(&deep);
        assert!(
            start.elapsed().as_secs_f64() < 2.0,
            "took {:?}",
            start.elapsed()
        );
        assert_eq!(map.find("worms[0][0]"), at(1, 11));
        for text in [
            "(",
            ")))",
            "\"unclosed",
            "/* unclosed",
            "r#\"unclosed",
            "'",
            "a:",
        ] {
            SourceMap::scan(text);
        }
    }
}
