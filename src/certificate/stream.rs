//! serde_json's pretty JSON written piece by piece: an object's entries one at a time, each value
//! pretty-printed on its own and indented to its depth, so that the certificate with every list
//! in full ([`super::write_json_full`]) goes straight to its file with the same bytes as
//! `serde_json::to_string_pretty` of the whole, without the whole ever being in memory.

use super::Claim;
use super::bounded::Deferred;
use serde::Serialize;
use serde_json::Value;
use std::io::{self, Write};

/// Writes through to `w`, indenting every new line by `depth` levels of two spaces: a value
/// pretty-printed on its own then sits at its place in the enclosing document. A JSON string
/// never holds a raw newline (it is escaped), so every newline is one between tokens.
struct Indent<'w> {
    w: &'w mut dyn Write,
    depth: usize,
}

impl Write for Indent<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut rest = buf;
        while let Some(i) = rest.iter().position(|&b| b == b'\n') {
            self.w.write_all(&rest[..=i])?;
            indent(self.w, self.depth)?;
            rest = &rest[i + 1..];
        }
        self.w.write_all(rest)?;
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        self.w.flush()
    }
}

fn indent(w: &mut dyn Write, depth: usize) -> io::Result<()> {
    for _ in 0..depth {
        w.write_all(b"  ")?;
    }
    Ok(())
}

/// A writer of one value at a nesting depth.
type WriteAt<'a> = Box<dyn FnOnce(&mut dyn Write, usize) -> io::Result<()> + 'a>;

/// One entry of an object: its key and the writer of its value.
pub(super) struct Entry<'a> {
    key: String,
    write: WriteAt<'a>,
}

impl<'a> Entry<'a> {
    /// An entry whose value is serialised as it is.
    pub fn value<T: Serialize + ?Sized>(key: &str, v: &'a T) -> Entry<'a> {
        Entry::with(key, move |w, depth| pretty(w, depth, v))
    }

    /// An entry whose value `write` writes at the depth it is given.
    pub fn with(
        key: &str,
        write: impl FnOnce(&mut dyn Write, usize) -> io::Result<()> + 'a,
    ) -> Self {
        Entry {
            key: key.to_string(),
            write: Box::new(write),
        }
    }
}

/// `v` pretty-printed at nesting `depth`.
fn pretty<T: Serialize + ?Sized>(w: &mut dyn Write, depth: usize, v: &T) -> io::Result<()> {
    serde_json::to_writer_pretty(Indent { w, depth }, v).map_err(io::Error::other)
}

/// An object of `entries` at nesting `depth`, laid out as serde_json's pretty printer lays it.
pub(super) fn write_object<'a>(
    w: &mut dyn Write,
    depth: usize,
    entries: impl Iterator<Item = Entry<'a>>,
) -> io::Result<()> {
    w.write_all(b"{")?;
    let mut any = false;
    for e in entries {
        w.write_all(if any { b",\n" } else { b"\n" })?;
        indent(w, depth + 1)?;
        serde_json::to_writer(&mut *w, &e.key).map_err(io::Error::other)?;
        w.write_all(b": ")?;
        (e.write)(w, depth + 1)?;
        any = true;
    }
    if any {
        w.write_all(b"\n")?;
        indent(w, depth)?;
    }
    w.write_all(b"}")
}

/// A claim's entry, its evidence's `deferred` fields written in full where the evidence holds
/// their place (or as the whole evidence, for the field `""`).
pub(super) fn write_claim(
    w: &mut dyn Write,
    depth: usize,
    claim: &Claim,
    deferred: Vec<Deferred<'_>>,
) -> io::Result<()> {
    let evidence = move |w: &mut dyn Write, depth: usize| {
        let mut deferred = deferred;
        if let Some(i) = deferred.iter().position(|(path, _)| path.is_empty()) {
            let (_, write) = deferred.swap_remove(i);
            return write(&mut Indent { w, depth });
        }
        match &claim.evidence {
            Value::Object(map) => {
                let entries = map.iter().map(|(key, value)| {
                    match deferred.iter().position(|(path, _)| path == key) {
                        Some(i) => {
                            let (_, write) = deferred.swap_remove(i);
                            Entry::with(key, move |w, depth| write(&mut Indent { w, depth }))
                        }
                        None => Entry::value(key, value),
                    }
                });
                write_object(w, depth, entries)
            }
            other => pretty(w, depth, other),
        }
    };
    let entries = [
        Entry::value("statement", &claim.statement),
        Entry::value("reading", &claim.reading),
        Entry::value("holds", &claim.holds),
        Entry::value("status", &claim.status),
        Entry::value("counterexample", &claim.counterexample),
        Entry::with("evidence", evidence),
    ];
    write_object(w, depth, entries.into_iter())
}

#[cfg(test)]
mod tests {
    use super::{Entry, write_object};
    use serde::Serialize;

    #[derive(Serialize)]
    struct Whole<'a> {
        first: &'a serde_json::Value,
        second: Second,
        empty: Empty,
    }
    #[derive(Serialize)]
    struct Second {
        n: u32,
    }
    #[derive(Serialize)]
    struct Empty {}

    #[test]
    fn objects_are_laid_out_as_serde_json_pretty_prints_them() {
        let inner = serde_json::json!({ "a": [1, 2, { "b": [] }], "c": {}, "d": "x\ny" });
        let mut out = Vec::new();
        let entries = [
            Entry::value("first", &inner),
            Entry::with("second", |w, depth| {
                write_object(w, depth, [Entry::value("n", &3)].into_iter())
            }),
            Entry::with("empty", |w, depth| {
                write_object(w, depth, std::iter::empty())
            }),
        ];
        write_object(&mut out, 0, entries.into_iter()).unwrap();
        let whole = Whole {
            first: &inner,
            second: Second { n: 3 },
            empty: Empty {},
        };
        let expected = serde_json::to_string_pretty(&whole).unwrap();
        assert_eq!(String::from_utf8(out).unwrap(), expected);
    }
}
