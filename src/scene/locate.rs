//! Maps a field path of a scene (`worms[1].gait.frequency`) back to the line and column
//! where it is written in the RON text, so that semantic errors point at the source the
//! way syntax errors do. It is a small scanner over RON's structure (brackets, field
//! names, list elements, strings and comments), not a second parser: it only has to find
//! where each path starts.

use std::collections::HashMap;

/// A 1-based line and column in the scene text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Position {
    /// 1-based line.
    pub line: usize,
    /// 1-based column (in characters).
    pub column: usize,
}

/// The position of every field path and list element of a RON document.
#[derive(Debug, Default, Clone)]
pub struct SourceMap {
    positions: HashMap<String, Position>,
}

/// One open bracket while scanning: its path and, for lists, the next element index.
struct Frame {
    path: String,
    next_index: Option<usize>,
    expecting_element: bool,
}

impl SourceMap {
    /// Scan `text`; never fails (unbalanced input yields a partial map).
    pub fn scan(text: &str) -> Self {
        let mut map = SourceMap::default();
        let chars: Vec<char> = text.chars().collect();
        let mut stack: Vec<Frame> = vec![Frame {
            path: String::new(),
            next_index: None,
            expecting_element: false,
        }];
        // The path of the value being written right now (after `name:` or a list element).
        let mut current_value = String::new();
        let (mut line, mut column) = (1usize, 1usize);
        let mut i = 0;
        while i < chars.len() {
            let c = chars[i];
            let here = Position { line, column };
            let mut advance = 1;
            match c {
                '/' if chars.get(i + 1) == Some(&'/') => {
                    while i + advance < chars.len() && chars[i + advance] != '\n' {
                        advance += 1;
                    }
                }
                '/' if chars.get(i + 1) == Some(&'*') => {
                    advance = 2;
                    while i + advance + 1 < chars.len()
                        && !(chars[i + advance] == '*' && chars[i + advance + 1] == '/')
                    {
                        advance += 1;
                    }
                    advance += 2;
                }
                '"' => {
                    note_element(&mut stack, &mut current_value, &mut map, here);
                    while i + advance < chars.len() && chars[i + advance] != '"' {
                        if chars[i + advance] == '\\' {
                            advance += 1;
                        }
                        advance += 1;
                    }
                    advance += 1;
                }
                '(' | '[' | '{' => {
                    note_element(&mut stack, &mut current_value, &mut map, here);
                    stack.push(Frame {
                        path: current_value.clone(),
                        next_index: (c == '[').then_some(0),
                        expecting_element: c == '[',
                    });
                }
                ')' | ']' | '}' => {
                    if stack.len() > 1 {
                        stack.pop();
                    }
                    current_value = stack.last().map(|f| f.path.clone()).unwrap_or_default();
                }
                ',' => {
                    if let Some(top) = stack.last_mut() {
                        top.expecting_element = top.next_index.is_some();
                        current_value = top.path.clone();
                    }
                }
                c if c.is_alphanumeric() || c == '_' || c == '-' || c == '.' || c == '+' => {
                    let start = i;
                    while i + advance < chars.len()
                        && (chars[i + advance].is_alphanumeric()
                            || matches!(chars[i + advance], '_' | '-' | '.' | '+'))
                    {
                        advance += 1;
                    }
                    let word: String = chars[start..start + advance].iter().collect();
                    let mut j = start + advance;
                    while j < chars.len() && chars[j].is_whitespace() {
                        j += 1;
                    }
                    let is_field = chars.get(j) == Some(&':')
                        && stack.last().is_some_and(|f| f.next_index.is_none());
                    if is_field {
                        let parent = stack.last().map(|f| f.path.clone()).unwrap_or_default();
                        current_value = join(&parent, &word);
                        map.positions.entry(current_value.clone()).or_insert(here);
                    } else {
                        note_element(&mut stack, &mut current_value, &mut map, here);
                    }
                }
                _ => {}
            }
            for k in 0..advance {
                if let Some(&ch) = chars.get(i + k) {
                    if ch == '\n' {
                        line += 1;
                        column = 1;
                    } else {
                        column += 1;
                    }
                }
            }
            i += advance;
        }
        map
    }

    /// Where `path` is written, or where its nearest written ancestor is.
    pub fn find(&self, path: &str) -> Option<Position> {
        let mut candidate = path.to_string();
        loop {
            if let Some(p) = self.positions.get(&candidate) {
                return Some(*p);
            }
            let cut = candidate.rfind(['.', '['])?;
            candidate.truncate(cut);
        }
    }
}

/// Record the start of a list element, if the innermost bracket is a list awaiting one.
fn note_element(
    stack: &mut [Frame],
    current_value: &mut String,
    map: &mut SourceMap,
    here: Position,
) {
    if let Some(top) = stack.last_mut()
        && top.expecting_element
        && let Some(index) = top.next_index
    {
        top.expecting_element = false;
        top.next_index = Some(index + 1);
        *current_value = format!("{}[{index}]", top.path);
        map.positions.entry(current_value.clone()).or_insert(here);
    }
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

    #[test]
    fn finds_fields_and_list_elements() {
        let text = "Scene(\n  worms: [\n    (beads: 15),\n    (beads: 3, // two\n     bead_radius: -1.0),\n  ],\n  time: (step: Dt(0.1)),\n)";
        let map = SourceMap::scan(text);
        assert_eq!(map.find("worms"), Some(Position { line: 2, column: 3 }));
        assert_eq!(map.find("worms[0]"), Some(Position { line: 3, column: 5 }));
        assert_eq!(
            map.find("worms[1].bead_radius"),
            Some(Position { line: 5, column: 6 })
        );
        assert_eq!(
            map.find("time.step"),
            Some(Position {
                line: 7,
                column: 10
            })
        );
        // An unwritten field falls back to its nearest written ancestor.
        assert_eq!(
            map.find("worms[1].link_length"),
            Some(Position { line: 4, column: 5 })
        );
    }
}
