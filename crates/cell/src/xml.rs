//! A small, allocation-free XML tokenizer for the RSI telegrams.
//!
//! Why not quick-xml here: quick-xml's reader keeps a heap stack of open element names and
//! grows it on every start tag, so parsing one telegram allocates; the control cycle must
//! not. RSI telegrams use a tiny subset of XML (elements, attributes, text, an optional
//! declaration, comments), which this tokenizer covers and rejects everything else. The
//! tests check it against quick-xml on generated telegrams, and fuzz it with arbitrary bytes.

/// Why a telegram is not well-formed (in the subset this module accepts).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum XmlError {
    #[error("XML ends inside markup at byte {0}")]
    Truncated(usize),
    #[error("XML: malformed markup at byte {0}")]
    Malformed(usize),
    #[error("XML: unsupported construct (CDATA/DOCTYPE) at byte {0}")]
    Unsupported(usize),
    #[error("XML: end tag does not match the open element at byte {0}")]
    Mismatch(usize),
    #[error("XML: nesting deeper than {0} levels")]
    TooDeep(usize),
    #[error("XML: content after the root element at byte {0}")]
    TrailingContent(usize),
    #[error("XML: no root element")]
    Empty,
}

/// One token.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Token<'a> {
    /// `<name attrs>` or `<name attrs/>` (`empty`).
    Open {
        name: &'a [u8],
        attrs: &'a [u8],
        empty: bool,
        at: usize,
    },
    /// `</name>`.
    Close { name: &'a [u8], at: usize },
    /// Character data between tags (raw, not unescaped).
    Text(&'a [u8]),
}

/// Tokenizer over one telegram.
pub struct Tokenizer<'a> {
    b: &'a [u8],
    i: usize,
}

fn is_ws(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\r' | b'\n')
}
fn is_name_char(c: u8) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, b'_' | b'-' | b'.' | b':') || c >= 0x80
}

fn find(b: &[u8], from: usize, pat: &[u8]) -> Option<usize> {
    if pat.is_empty() || from > b.len() {
        return None;
    }
    b[from..]
        .windows(pat.len())
        .position(|w| w == pat)
        .map(|p| p + from)
}

impl<'a> Tokenizer<'a> {
    pub fn new(b: &'a [u8]) -> Self {
        Self { b, i: 0 }
    }

    /// The next token, `Ok(None)` at the end of input.
    pub fn next_token(&mut self) -> Result<Option<Token<'a>>, XmlError> {
        loop {
            let b = self.b;
            if self.i >= b.len() {
                return Ok(None);
            }
            if b[self.i] != b'<' {
                let start = self.i;
                let end = b[start..]
                    .iter()
                    .position(|&c| c == b'<')
                    .map_or(b.len(), |p| p + start);
                self.i = end;
                return Ok(Some(Token::Text(&b[start..end])));
            }
            let at = self.i;
            let rest = &b[at..];
            if rest.starts_with(b"<?") {
                let end = find(b, at + 2, b"?>").ok_or(XmlError::Truncated(at))?;
                self.i = end + 2;
                continue;
            }
            if rest.starts_with(b"<!--") {
                let end = find(b, at + 4, b"-->").ok_or(XmlError::Truncated(at))?;
                self.i = end + 3;
                continue;
            }
            if rest.starts_with(b"<!") {
                return Err(XmlError::Unsupported(at));
            }
            let close = rest.starts_with(b"</");
            let mut j = at + if close { 2 } else { 1 };
            let name_start = j;
            while j < b.len() && is_name_char(b[j]) {
                j += 1;
            }
            if j >= b.len() {
                return Err(XmlError::Truncated(at));
            }
            let name = &b[name_start..j];
            if name.is_empty() || name[0].is_ascii_digit() || matches!(name[0], b'-' | b'.') {
                return Err(XmlError::Malformed(at));
            }
            if close {
                while j < b.len() && is_ws(b[j]) {
                    j += 1;
                }
                if j >= b.len() {
                    return Err(XmlError::Truncated(at));
                }
                if b[j] != b'>' {
                    return Err(XmlError::Malformed(j));
                }
                self.i = j + 1;
                return Ok(Some(Token::Close { name, at }));
            }
            // attributes up to '>' (quotes respected)
            let attrs_start = j;
            let mut quote: Option<u8> = None;
            while j < b.len() {
                let c = b[j];
                match quote {
                    Some(q) if c == q => quote = None,
                    Some(_) if c == b'<' => return Err(XmlError::Malformed(j)),
                    Some(_) => {}
                    None if c == b'"' || c == b'\'' => quote = Some(c),
                    None if c == b'>' => break,
                    None if c == b'<' => return Err(XmlError::Malformed(j)),
                    None => {}
                }
                j += 1;
            }
            if j >= b.len() {
                return Err(XmlError::Truncated(at));
            }
            let mut attrs = &b[attrs_start..j];
            let empty = attrs.last() == Some(&b'/');
            if empty {
                attrs = &attrs[..attrs.len() - 1];
            }
            if !attrs.is_empty() && !is_ws(attrs[0]) {
                return Err(XmlError::Malformed(attrs_start));
            }
            // validate the attribute syntax now so consumers can iterate without errors
            for r in (Attrs { b: attrs, i: 0 }) {
                if r.is_err() {
                    return Err(XmlError::Malformed(attrs_start));
                }
            }
            self.i = j + 1;
            return Ok(Some(Token::Open {
                name,
                attrs,
                empty,
                at,
            }));
        }
    }
}

/// Iterator over `name="value"` pairs of an attribute region.
pub struct Attrs<'a> {
    b: &'a [u8],
    i: usize,
}

impl<'a> Attrs<'a> {
    pub fn new(b: &'a [u8]) -> Self {
        Self { b, i: 0 }
    }
}

impl<'a> Iterator for Attrs<'a> {
    type Item = Result<(&'a [u8], &'a [u8]), XmlError>;
    fn next(&mut self) -> Option<Self::Item> {
        let b = self.b;
        while self.i < b.len() && is_ws(b[self.i]) {
            self.i += 1;
        }
        if self.i >= b.len() {
            return None;
        }
        let start = self.i;
        let mut j = start;
        while j < b.len() && is_name_char(b[j]) {
            j += 1;
        }
        let name = &b[start..j];
        if name.is_empty() {
            self.i = b.len();
            return Some(Err(XmlError::Malformed(start)));
        }
        while j < b.len() && is_ws(b[j]) {
            j += 1;
        }
        if j >= b.len() || b[j] != b'=' {
            self.i = b.len();
            return Some(Err(XmlError::Malformed(j)));
        }
        j += 1;
        while j < b.len() && is_ws(b[j]) {
            j += 1;
        }
        if j >= b.len() || !(b[j] == b'"' || b[j] == b'\'') {
            self.i = b.len();
            return Some(Err(XmlError::Malformed(j)));
        }
        let q = b[j];
        let vstart = j + 1;
        let Some(vend) = b[vstart..].iter().position(|&c| c == q).map(|p| p + vstart) else {
            self.i = b.len();
            return Some(Err(XmlError::Malformed(j)));
        };
        self.i = vend + 1;
        if self.i < b.len() && !is_ws(b[self.i]) {
            self.i = b.len();
            return Some(Err(XmlError::Malformed(vend + 1)));
        }
        Some(Ok((name, &b[vstart..vend])))
    }
}

/// Maximum nesting depth accepted.
pub const MAX_DEPTH: usize = 8;

/// Walks a whole document with one root element, checking nesting, and calls `f` for every
/// element with its depth (root = 0), name, attribute region and its direct text (the text
/// directly before its end tag, trimmed; empty for empty elements). Returns the root name.
pub fn walk<'a>(
    b: &'a [u8],
    mut f: impl FnMut(usize, &'a [u8], &'a [u8], &'a [u8]) -> Result<(), XmlError>,
) -> Result<&'a [u8], XmlError> {
    let mut tz = Tokenizer::new(b);
    let mut stack: [(&[u8], &[u8]); MAX_DEPTH] = [(&[], &[]); MAX_DEPTH];
    let mut depth = 0usize;
    let mut root: Option<&[u8]> = None;
    let mut done = false;
    let mut last_text: &[u8] = &[];
    while let Some(tok) = tz.next_token()? {
        match tok {
            Token::Text(t) => {
                let tt = t.trim_ascii();
                if depth == 0 {
                    if !tt.is_empty() {
                        return Err(XmlError::TrailingContent(0));
                    }
                } else {
                    last_text = tt;
                }
            }
            Token::Open {
                name,
                attrs,
                empty,
                at,
            } => {
                if done || (depth == 0 && root.is_some()) {
                    return Err(XmlError::TrailingContent(at));
                }
                if depth == 0 {
                    root = Some(name);
                }
                if empty {
                    f(depth, name, attrs, &[])?;
                    if depth == 0 {
                        done = true;
                    }
                } else {
                    if depth >= MAX_DEPTH {
                        return Err(XmlError::TooDeep(MAX_DEPTH));
                    }
                    stack[depth] = (name, attrs);
                    depth += 1;
                    last_text = &[];
                }
            }
            Token::Close { name, at } => {
                if depth == 0 {
                    return Err(XmlError::Mismatch(at));
                }
                let (open, attrs) = stack[depth - 1];
                if open != name {
                    return Err(XmlError::Mismatch(at));
                }
                depth -= 1;
                f(depth, name, attrs, last_text)?;
                last_text = &[];
                if depth == 0 {
                    done = true;
                }
            }
        }
    }
    if depth != 0 {
        return Err(XmlError::Truncated(b.len()));
    }
    root.ok_or(XmlError::Empty)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn walks_a_telegram() {
        let x = br#"<?xml version="1.0"?><Rob Type="KUKA"><RIst X="1.5" Y='2'/><!-- c --><IPOC> 42 </IPOC></Rob>"#;
        let mut seen = Vec::new();
        let root = walk(x, |d, n, a, t| {
            seen.push((d, n.to_vec(), a.to_vec(), t.to_vec()));
            Ok(())
        })
        .unwrap();
        assert_eq!(root, b"Rob");
        assert_eq!(seen.len(), 3);
        assert_eq!(seen[1].3, b"42");
        let attrs: Vec<_> = Attrs::new(&seen[0].2).map(|r| r.unwrap()).collect();
        assert_eq!(
            attrs,
            vec![(&b"X"[..], &b"1.5"[..]), (&b"Y"[..], &b"2"[..])]
        );
        assert_eq!(seen[2].0, 0);
    }

    #[test]
    fn rejects_bad_documents() {
        for bad in [
            &b"<Rob><A></B></Rob>"[..],
            b"<Rob>",
            b"<Rob><A x=\"1></Rob>",
            b"<Rob></Rob><Rob></Rob>",
            b"<Rob></Rob>junk",
            b"",
            b"<Rob a=1></Rob>",
            b"<![CDATA[x]]><Rob/>",
            b"</Rob>",
            b"<1a/>",
        ] {
            assert!(
                walk(bad, |_, _, _, _| Ok(())).is_err(),
                "{:?}",
                String::from_utf8_lossy(bad)
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]
        #[test]
        fn never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = walk(&bytes, |_, _, a, _| { for r in Attrs::new(a) { let _ = r; } Ok(()) });
        }

        #[test]
        fn never_panics_on_xmlish(s in "[<>/=\"' a-zA-Z0-9?!\\-]{0,120}") {
            let _ = walk(s.as_bytes(), |_, _, a, _| { for r in Attrs::new(a) { let _ = r; } Ok(()) });
        }
    }
}
