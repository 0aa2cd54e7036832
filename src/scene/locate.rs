//! Finds where a field path (`apples[1].radius`) is written in a RON text.
//!
//! RON reports line and column for syntax and type errors, but serde forgets positions once a value
//! is deserialised, so the semantic checks (radius ≤ 0, overlapping bases, ...) would otherwise only
//! name a field. This walks the text's brackets, skipping strings and comments, just far enough to
//! find the value a path points at. It understands named and unnamed structs, lists, and enum
//! variants wrapping a value (`Procedural(count: 3)` or `Explicit([...])`).

/// One step of a field path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PathSeg {
    Field(&'static str),
    Index(usize),
}

/// A 1-based line and column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextPos {
    pub line: usize,
    pub col: usize,
}

/// Renders a path as `apples[1].radius`.
pub fn path_to_string(path: &[PathSeg]) -> String {
    let mut out = String::new();
    for seg in path {
        match seg {
            PathSeg::Field(name) => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(name);
            }
            PathSeg::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    out
}

/// The position of the value at `path`, or of the deepest enclosing value that could be found.
pub fn locate(text: &str, path: &[PathSeg]) -> Option<TextPos> {
    let tokens = tokenize(text);
    let mut at = first_value(&tokens)?;
    for seg in path {
        match find_child(&tokens, at, seg) {
            Some(next) => at = next,
            None => break,
        }
    }
    Some(position_of(text, tokens[at].offset))
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Tok {
    Open(char),
    Close,
    Comma,
    Colon,
    Ident,
    Other,
}

#[derive(Clone, Debug)]
struct Token<'a> {
    kind: Tok,
    text: &'a str,
    offset: usize,
}

fn tokenize(text: &str) -> Vec<Token<'_>> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        let start = i;
        match c {
            b' ' | b'\t' | b'\r' | b'\n' => i += 1,
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i + 1 < bytes.len() && !(bytes[i] == b'*' && bytes[i + 1] == b'/') {
                    i += 1;
                }
                i += 2;
            }
            b'"' => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
                i += 1;
                out.push(Token { kind: Tok::Other, text: &text[start..i.min(text.len())], offset: start });
            }
            b'#' => {
                // `#![enable(...)]` attributes: skip to the closing bracket.
                while i < bytes.len() && bytes[i] != b']' {
                    i += 1;
                }
                i += 1;
            }
            b'(' | b'[' | b'{' => {
                out.push(Token { kind: Tok::Open(c as char), text: &text[i..i + 1], offset: start });
                i += 1;
            }
            b')' | b']' | b'}' => {
                out.push(Token { kind: Tok::Close, text: &text[i..i + 1], offset: start });
                i += 1;
            }
            b',' => {
                out.push(Token { kind: Tok::Comma, text: ",", offset: start });
                i += 1;
            }
            b':' => {
                out.push(Token { kind: Tok::Colon, text: ":", offset: start });
                i += 1;
            }
            _ => {
                while i < bytes.len() && !b" \t\r\n()[]{},:\"/".contains(&bytes[i]) {
                    i += 1;
                }
                if i == start {
                    i += 1;
                }
                let word = &text[start..i];
                let is_ident = word.chars().next().is_some_and(|ch| ch.is_alphabetic() || ch == '_');
                out.push(Token { kind: if is_ident { Tok::Ident } else { Tok::Other }, text: word, offset: start });
            }
        }
    }
    out
}

fn first_value(tokens: &[Token]) -> Option<usize> {
    if tokens.is_empty() { None } else { Some(0) }
}

/// Index of the token just after the value starting at `at`.
fn skip_value(tokens: &[Token], mut at: usize) -> usize {
    if at < tokens.len() && tokens[at].kind == Tok::Ident {
        at += 1;
        if at >= tokens.len() || !matches!(tokens[at].kind, Tok::Open(_)) {
            return at;
        }
    }
    if at < tokens.len() && matches!(tokens[at].kind, Tok::Open(_)) {
        let mut depth = 0usize;
        while at < tokens.len() {
            match tokens[at].kind {
                Tok::Open(_) => depth += 1,
                Tok::Close => {
                    depth -= 1;
                    if depth == 0 {
                        return at + 1;
                    }
                }
                _ => {}
            }
            at += 1;
        }
        return at;
    }
    at + 1
}

/// The token opening the bracketed body of the value at `at` (skipping a struct or variant name).
fn body_open(tokens: &[Token], at: usize) -> Option<usize> {
    let open = if tokens.get(at)?.kind == Tok::Ident { at + 1 } else { at };
    matches!(tokens.get(open)?.kind, Tok::Open(_)).then_some(open)
}

/// Start of each element of the bracketed body opened at `open`, with its `key:` if it has one.
fn elements<'a>(tokens: &'a [Token], open: usize) -> Vec<(Option<&'a str>, usize)> {
    let mut out = Vec::new();
    let mut at = open + 1;
    while at < tokens.len() && tokens[at].kind != Tok::Close {
        if tokens[at].kind == Tok::Comma {
            at += 1;
            continue;
        }
        if tokens[at].kind == Tok::Ident && tokens.get(at + 1).map(|t| t.kind) == Some(Tok::Colon) {
            let key = tokens[at].text;
            let value = at + 2;
            out.push((Some(key), value));
            at = skip_value(tokens, value);
        } else {
            out.push((None, at));
            at = skip_value(tokens, at);
        }
    }
    out
}

fn find_child(tokens: &[Token], at: usize, seg: &PathSeg) -> Option<usize> {
    let open = body_open(tokens, at)?;
    let elems = elements(tokens, open);
    let found = match seg {
        PathSeg::Field(name) => elems.iter().find(|(k, _)| *k == Some(*name)).map(|&(_, v)| v),
        PathSeg::Index(i) if tokens[open].kind == Tok::Open('[') => elems.get(*i).map(|&(_, v)| v),
        PathSeg::Index(_) => None,
    };
    // A variant wrapping one value (`Explicit([...])`, `Procedural((...))`): look inside it.
    found.or_else(|| match elems.as_slice() {
        [(None, inner)] => find_child(tokens, *inner, seg),
        _ => None,
    })
}

fn position_of(text: &str, offset: usize) -> TextPos {
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(offset, |nl| offset - nl - 1) + 1;
    TextPos { line, col }
}

#[cfg(test)]
mod tests {
    use super::*;
    use PathSeg::*;

    const TEXT: &str = r#"// a scene
#![enable(implicit_some)]
(
    name: "x, y",
    arms: [
        (role: Grasp, base: (position: (0, 0, 0))),
        (role: Search, /* note */ base: (position: (1.2, 0, 0))),
    ],
    apples: Explicit([
        (label: "A", position: (0.1, 0.2, 0.3), radius: 0.04),
        (label: "B", position: (0.1, 0.2, 0.3), radius: -1),
    ]),
    tree: Procedural(height: 2.0, seed: 3),
)
"#;

    #[test]
    fn finds_nested_fields_and_list_items() {
        let at = |p: &[PathSeg]| locate(TEXT, p).map(|t| (t.line, t.col));
        assert_eq!(at(&[Field("name")]), Some((4, 11)));
        assert_eq!(at(&[Field("arms"), Index(1), Field("base"), Field("position")]), Some((7, 52)));
        assert_eq!(at(&[Field("apples"), Index(1), Field("radius")]), Some((11, 57)));
        assert_eq!(at(&[Field("tree"), Field("seed")]), Some((13, 41)));
    }

    #[test]
    fn falls_back_to_the_deepest_known_value() {
        let pos = locate(TEXT, &[Field("arms"), Index(0), Field("camera")]).unwrap();
        assert_eq!((pos.line, pos.col), (6, 9));
    }

    #[test]
    fn renders_paths() {
        assert_eq!(path_to_string(&[Field("apples"), Index(2), Field("radius")]), "apples[2].radius");
    }
}
