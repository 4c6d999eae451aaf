//! Random and mutated text for the property tests of file parsers: a valid file with a few
//! edits (characters deleted, inserted or replaced by ones that upset CSV and number parsing,
//! lines duplicated, deleted or swapped, a cell replaced by a large number), or text from
//! scratch. Shared by the parser tests of laserprof-accel and laserprof-pipe.

use proptest::prelude::*;

/// Characters that make CSV and numbers go wrong in interesting ways.
const NASTY: &[char] = &[
    ',', '\n', '\r', '"', ' ', '-', '+', '.', 'e', 'E', '0', '9', 'F', 'R', 'X', 'N', 'a', '#',
    '\u{feff}', '\u{0}', 'é',
];

/// One edit of a text.
#[derive(Debug, Clone)]
enum Edit {
    Delete(usize),
    Insert(usize, char),
    Replace(usize, char),
    DuplicateLine(usize),
    DeleteLine(usize),
    SwapLines(usize, usize),
    /// Replaces the cell at (line, cell) with a number, e.g. a huge index.
    Number(usize, usize, u64),
}

fn edit() -> impl Strategy<Value = Edit> {
    let c = proptest::sample::select(NASTY);
    prop_oneof![
        any::<usize>().prop_map(Edit::Delete),
        (any::<usize>(), c.clone()).prop_map(|(i, c)| Edit::Insert(i, c)),
        (any::<usize>(), c).prop_map(|(i, c)| Edit::Replace(i, c)),
        any::<usize>().prop_map(Edit::DuplicateLine),
        any::<usize>().prop_map(Edit::DeleteLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::SwapLines(a, b)),
        (
            any::<usize>(),
            0usize..8,
            prop_oneof![Just(u64::from(u32::MAX)), Just(99_999_999), 0u64..200_000]
        )
            .prop_map(|(l, c, v)| Edit::Number(l, c, v)),
    ]
}

fn apply(text: &str, edit: &Edit) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let at = |i: usize, n: usize| if n == 0 { 0 } else { i % n };
    match *edit {
        Edit::Delete(i) if !chars.is_empty() => {
            chars.remove(at(i, chars.len()));
        }
        Edit::Insert(i, c) => chars.insert(at(i, chars.len() + 1), c),
        Edit::Replace(i, c) if !chars.is_empty() => {
            let i = at(i, chars.len());
            chars[i] = c;
        }
        Edit::DuplicateLine(i) if !lines.is_empty() => {
            let i = at(i, lines.len());
            lines.insert(i, lines[i].clone());
            return lines.join("\n");
        }
        Edit::DeleteLine(i) if !lines.is_empty() => {
            lines.remove(at(i, lines.len()));
            return lines.join("\n");
        }
        Edit::SwapLines(a, b) if !lines.is_empty() => {
            let n = lines.len();
            lines.swap(at(a, n), at(b, n));
            return lines.join("\n");
        }
        Edit::Number(l, c, v) if !lines.is_empty() => {
            let l = at(l, lines.len());
            let mut cells: Vec<String> = lines[l].split(',').map(str::to_string).collect();
            let c = at(c, cells.len());
            cells[c] = v.to_string();
            lines[l] = cells.join(",");
            return lines.join("\n");
        }
        _ => {}
    }
    chars.into_iter().collect()
}

pub fn mutated(base: &'static str) -> impl Strategy<Value = String> {
    proptest::collection::vec(edit(), 1..6).prop_map(move |edits| {
        edits
            .iter()
            .fold(base.to_string(), |text, e| apply(&text, e))
    })
}

/// Text from the nasty characters and digits, or any characters at all.
pub fn random_text() -> impl Strategy<Value = String> {
    prop_oneof![
        proptest::collection::vec(proptest::sample::select(NASTY), 0..300)
            .prop_map(|c| c.into_iter().collect()),
        ".{0,300}",
    ]
}
